"""The ``skgranular`` command line (also ``python -m skgranular``)."""

from __future__ import annotations

import argparse
import pickle
import sys
import zipfile
from collections.abc import Sequence

from skgranular.cli._columns import (
    HEIGHT_HELP,
    add_physical_arguments,
    column_from_args,
    ensemble_forecast,
    ensemble_summary,
    physical_summary,
)
from skgranular.core.quantities import FRONT_THRESHOLD, runout_distance
from skgranular.forecasting.persistence import FORMATS, MODEL_RECORD

__all__ = ["main"]


FORCE_HINT = "use --force"
#: The attribute a pickled model file records its format under (format 1 and later).
_MODEL_RECORD = MODEL_RECORD


def _load_model(path: str):
    """The fitted forecaster in the model file ``path``, checked: a file that is not a
    model is a one-line ValueError naming it; an older skgranular's model a warning.

    Both formats load: npz files, which run no code, and pickles (the model files of
    skgranular 0.1, and ``fit --format pickle``), which run the code they hold, as
    ``forecast --model`` always has: the command line's user names the file to trust.
    """
    from skgranular.forecasting.forecaster import CollapseForecaster
    from skgranular.forecasting.persistence import is_pickle, load_model

    pickled = is_pickle(path)
    try:
        model = load_model(path, allow_pickle=pickled)
    except ValueError as exc:
        raise ValueError(f"--model: {exc}") from None
    if not isinstance(model, CollapseForecaster):
        raise ValueError(
            f"--model {path!r} holds a {type(model).__module__}.{type(model).__qualname__}, "
            "not a CollapseForecaster written by 'skgranular fit'."
        )
    if getattr(model, "fit_mode_", "configurations") == "rows":
        raise ValueError(
            f"--model {path!r} holds a CollapseForecaster fitted on site rows (row mode): it "
            "predicts one step of given rows, not a collapse; fit one on configurations with "
            "'skgranular fit'."
        )
    return model


def _check_outputs(args: argparse.Namespace, figure: bool = True, kind: str = "profiles") -> None:
    """Refuse bad or existing output paths before any work: suffixes the writers do not
    write, two outputs at one path, an existing file without ``--force``."""
    import os

    from skgranular._atomic import check_destination

    outputs = [("--output", args.output)]
    if figure:
        outputs.append(("--figure", args.figure))
    outputs = [(flag, path) for flag, path in outputs if path]
    inputs = [("--model", getattr(args, "model", None))]
    inputs += [("--trajectories", p) for p in getattr(args, "trajectories", None) or []]
    for flag, path in outputs:
        for in_flag, source in inputs:
            if source and os.path.realpath(path) == os.path.realpath(source):
                raise ValueError(f"{flag} {path!r} is the {in_flag} file: it would be replaced.")
    if len(outputs) == 2 and os.path.abspath(outputs[0][1]) == os.path.abspath(outputs[1][1]):
        raise ValueError(f"--output and --figure name the same file {outputs[0][1]!r}.")
    for flag, path in outputs:
        ext = os.path.splitext(path)[1].lower()
        if flag == "--output" and kind == "profiles" and ext not in (".npz", ".csv"):
            raise ValueError(f"--output must end in .npz or .csv (in any case), got {path!r}.")
        if flag == "--figure":
            from matplotlib.backend_bases import FigureCanvasBase

            formats = sorted(FigureCanvasBase.get_supported_filetypes())
            if ext[1:] not in formats:
                raise ValueError(
                    f"--figure must end in one of {', '.join('.' + f for f in formats)}, "
                    f"got {path!r}."
                )
        check_destination(path, args.force, hint=FORCE_HINT)


def _wrote(args: argparse.Namespace, path: str, existed: bool) -> None:
    if not args.quiet:
        print(f"wrote {path}" + (" (replaced the old file)" if existed else ""))


def _write(traj, args: argparse.Namespace, title: str) -> None:
    """Write a trajectory to ``--output`` (.npz or .csv) and a figure to ``--figure``,
    each atomically, at exactly the paths given."""
    import os

    from skgranular._atomic import atomic_path

    if args.output:
        from skgranular.io.profiles import save_profiles

        existed = os.path.lexists(args.output)
        units = "physical" if "physical_column" in traj.settings else "scaled"
        save_profiles(traj, args.output, overwrite=args.force, units=units)
        _wrote(args, args.output, existed)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        from skgranular.plotting import plot_profiles

        ax = plot_profiles(traj.to_physical() if "physical_column" in traj.settings else traj)
        ax.set_title(title)
        ax.figure.tight_layout()
        existed = os.path.lexists(args.figure)
        with atomic_path(args.figure, args.force, hint=FORCE_HINT) as tmp:
            ax.figure.savefig(tmp, dpi=120)
        _wrote(args, args.figure, existed)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from skgranular.solver import simulate_collapse

    column = column_from_args(args)
    _check_outputs(args)

    kwargs = {"dx": args.dx, "t_end": args.t_end, "output_interval": args.output_interval}
    if column is not None:
        traj = simulate_collapse(column=column, **kwargs)
    elif args.aspect_ratio is not None:
        traj = simulate_collapse(args.aspect_ratio, **kwargs)
    else:
        traj = simulate_collapse(column_width=args.column_width, **kwargs)
    if not args.quiet and column is not None:
        print(f"simulated {column}: {traj.n_times} profiles; {physical_summary(traj)}")
    elif not args.quiet:
        rest = "not at rest" if traj.t_rest is None else f"at rest at t = {traj.t_rest:.4g}"
        print(
            f"simulated A = {traj.aspect_ratio:.4g} (L = {traj.column_width:.4g}): "
            f"{traj.n_times} profiles, {rest}, runout {runout_distance(traj):.4g} "
            f"(front at h = {FRONT_THRESHOLD:g}), "
            f"{traj.settings['n_steps']} steps in {traj.settings['wall_time']:.3g} s"
        )
    _write(traj, args, f"Collapse of a column, A = {traj.aspect_ratio:.3g}")
    return 0


def _log(args):
    if args.quiet:
        return None
    return lambda message: print(message, flush=True)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from skgranular.experiments import reproduce

    results = reproduce(
        full=args.full,
        output_dir=args.output_dir,
        memory=args.memory,
        log=_log(args),
        overwrite=args.force,
    )
    if not args.quiet:
        from skgranular.experiments import results_table

        print(results_table(results))
        print(f"figures and tables in {args.output_dir}")
    return 0


def _material(args: argparse.Namespace) -> dict:
    """``fit --friction PHI DELTA --gravity G``: the scaling of dimensional profiles."""
    given = {}
    if args.friction is not None:
        given.update(
            internal_friction_angle=args.friction[0], basal_friction_angle=args.friction[1]
        )
    if args.gravity is not None:
        given["g"] = args.gravity
    if given and args.h0 is None:
        raise ValueError("--friction and --gravity scale dimensional profiles: give --h0 too.")
    return given


def _cmd_fit(args: argparse.Namespace) -> int:
    import warnings

    from skgranular.forecasting.forecaster import CollapseForecaster, rbf_pipeline
    from skgranular.forecasting.persistence import save_model
    from skgranular.io.profiles import load_profiles

    _check_outputs(args, figure=False, kind="model")
    pipe = rbf_pipeline(args.framework, args.dx, args.dt, args.epsilon, args.n_centers, args.alpha)
    pipe[0].set_params(radius=args.radius)
    configs = []
    for path in args.trajectories or []:
        try:
            configs.append(load_profiles(path, h0=args.h0, **_material(args)))
        except ValueError as exc:
            raise ValueError(f"--trajectories: {exc}") from None
    configs += list(args.aspect_ratios or [])
    if not configs:
        raise ValueError("give --aspect-ratios or --trajectories to learn from")
    forecaster = CollapseForecaster(pipe, solver_dx=args.solver_dx, memory=args.memory)
    log = _log(args)
    if log:
        log(f"fitting on {len(configs)} configuration(s) ...")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster.fit(configs)
    for w in caught:
        if log:
            log(f"warning: {w.message}")

    try:
        save_model(forecaster, args.output, format=args.format, overwrite=args.force)
    except FileExistsError as exc:  # appeared since the check: the same hint
        raise FileExistsError(f"{exc} ({FORCE_HINT})") from None
    if log:
        log(f"{forecaster.n_training_rows_} rows collected; wrote {args.output}")
    return 0


def _cmd_forecast(args: argparse.Namespace) -> int:
    import warnings

    column = column_from_args(args)
    _check_outputs(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster = _load_model(args.model)
    for w in caught:
        print(f"skgranular forecast: warning: {w.message}", file=sys.stderr)
    if args.on_failure:
        forecaster.set_params(on_failure=args.on_failure)
    config = column if column is not None else args.aspect_ratio
    name = str(column) if column is not None else f"A = {args.aspect_ratio:g}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if args.ensemble is not None:
            members = ensemble_forecast(forecaster, config, args)
            pred = members.mean_trajectory()
        else:
            [pred] = forecaster.predict([config])
    for w in caught:
        print(f"skgranular forecast: warning: {w.message}", file=sys.stderr)
    if args.ensemble is not None and not args.quiet:
        print(ensemble_summary(members, column))
    status = pred.rollout_status
    if not args.quiet:
        if column is not None:
            summary = physical_summary(pred)
        elif status.ok:
            summary = f"runout {runout_distance(pred):.4g} (front at h = {FRONT_THRESHOLD:g})"
        else:  # the front where the rollout stopped is no runout
            front = float(pred.front_position(FRONT_THRESHOLD)[-1])
            summary = f"failed: front {front:.4g} at its last good step (h = {FRONT_THRESHOLD:g})"
        print(
            f"forecast {name}: {pred.n_times - 1} steps to t = {pred.t[-1]:.4g} (scaled), "
            f"{summary}, status: {status.cause}"
        )
    _write(pred, args, f"Forecast of {name}")
    return 0 if status.ok else 3


def _radius(text: str):
    """``--radius``: a positive integer or ``auto``."""
    if text == "auto":
        return text
    value = int(text) if text.isdigit() else 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer or 'auto', got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    from skgranular.core.defaults import PIPELINE_DEFAULTS as D
    from skgranular.learning.frameworks import FRAMEWORKS

    memory_help = "folder to cache simulations in (it holds pickles: use one only you write to)"
    force_help = "replace output files that already exist (without it they are an error)"
    parser = argparse.ArgumentParser(
        prog="skgranular", description="Data-driven modelling of granular column collapse."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate one collapse with the bundled solver")
    which = sim.add_mutually_exclusive_group(required=True)
    which.add_argument("--aspect-ratio", type=float, help="initial aspect ratio A = h0 / l0")
    which.add_argument("--column-width", type=float, help="initial width L in scaled units")
    which.add_argument("--height", type=float, help=HEIGHT_HELP)
    add_physical_arguments(sim)
    scaled = "in the scaled units of eq. 3, also for a physical column"
    sim.add_argument("--dx", type=float, default=0.005, help=f"cell size {scaled} (default 0.005)")
    sim.add_argument(
        "--t-end", type=float, default=None, help=f"final time {scaled} (default: at rest)"
    )
    sim.add_argument(
        "--output-interval",
        type=float,
        default=0.005,
        help=f"time between stored profiles {scaled} (default 0.005)",
    )
    sim.add_argument("--output", help="write the trajectory to this .npz or .csv file")
    sim.add_argument("--figure", help="write a figure of the profiles to this file (.png, .pdf)")
    sim.add_argument("--quiet", action="store_true", help="print nothing but errors")
    sim.add_argument("--force", action="store_true", help=force_help)
    sim.set_defaults(func=_cmd_simulate)

    rep = sub.add_parser("reproduce", help="reproduce the paper's experiments (Figs. 3-6)")
    rep.add_argument(
        "--full", action="store_true", help="the paper's sizes (minutes) instead of quick mode"
    )
    rep.add_argument("--output-dir", default="paper-results", help="folder for figures, tables")
    rep.add_argument("--memory", default=None, help=memory_help)
    rep.add_argument("--quiet", action="store_true", help="print nothing but errors")
    rep.add_argument("--force", action="store_true", help=force_help)
    rep.set_defaults(func=_cmd_reproduce)

    fit = sub.add_parser("fit", help="fit a forecaster and save it with joblib")
    fit.add_argument("--aspect-ratios", type=float, nargs="+", help="columns to simulate")
    fit.add_argument(
        "--trajectories",
        nargs="+",
        help="profiles to learn from: .npz trajectories or .csv/.npz profiles",
    )
    fit.add_argument(
        "--h0",
        type=float,
        default=None,
        help="initial column height of dimensional profiles (scaled by eq. 3)",
    )
    fit.add_argument(
        "--friction",
        type=float,
        nargs=2,
        metavar=("PHI", "DELTA"),
        help="with --h0: the internal and basal friction angles (degrees) of the scaling "
        "(default 27.4 22)",
    )
    fit.add_argument("--gravity", type=float, help="with --h0: g in m/s^2 (default 9.81)")
    fit.add_argument("--framework", choices=sorted(FRAMEWORKS), default=D["framework"])
    in_scaled = "in the scaled units of eq. 3, also with --h0"
    fit.add_argument(
        "--dx",
        type=float,
        default=D["dx"],
        help=f"stencil spacing {in_scaled} (default %(default)s)",
    )
    fit.add_argument(
        "--dt", type=float, default=D["dt"], help=f"time step {in_scaled} (default %(default)s)"
    )
    fit.add_argument(
        "--radius",
        type=_radius,
        default=1,
        help="stencil half-width: an integer, or 'auto' (from the data's Courant number)",
    )
    fit.add_argument("--epsilon", type=float, default=D["epsilon"])
    fit.add_argument("--alpha", type=float, default=D["alpha"])
    fit.add_argument("--n-centers", type=int, default=D["n_centers"])
    fit.add_argument(
        "--solver-dx",
        type=float,
        default=0.005,
        help=f"the solver's cell size {in_scaled} (default %(default)s)",
    )
    fit.add_argument("--memory", default=None, help=memory_help)
    fit.add_argument("--output", required=True, help="where to write the fitted model")
    fit.add_argument(
        "--format",
        choices=FORMATS,
        default="npz",
        help="model file format: npz (arrays and JSON; loading it runs no code, the default) "
        "or pickle (loading it runs the code it holds)",
    )
    fit.add_argument("--quiet", action="store_true", help="print nothing but errors")
    fit.add_argument("--force", action="store_true", help=force_help)
    fit.set_defaults(func=_cmd_fit)

    fc = sub.add_parser("forecast", help="forecast a new column with a fitted model")
    fc.add_argument(
        "--model",
        required=True,
        help="a model written by 'skgranular fit'; it is a pickle, and loading it runs the "
        "code it holds: load only files you trust (a file that does not hold a model, or "
        "holds one of a newer format, is refused once loaded)",
    )
    column = fc.add_mutually_exclusive_group(required=True)
    column.add_argument("--aspect-ratio", type=float, help="initial aspect ratio A = h0 / l0")
    column.add_argument("--height", type=float, help=HEIGHT_HELP)
    add_physical_arguments(fc)
    fc.add_argument("--on-failure", choices=["raise", "flag"], default=None)
    fc.add_argument(
        "--ensemble",
        type=int,
        metavar="N",
        help="also refit N members like the model, each with centres of its own, on its "
        "training data, and print the 90 %% band of the runout and stop time; --output "
        "and --figure get the members' mean",
    )
    fc.add_argument("--output", help="write the forecast to this .npz or .csv file")
    fc.add_argument("--figure", help="write a figure of the forecast profiles")
    fc.add_argument("--quiet", action="store_true", help="print nothing but errors")
    fc.add_argument("--force", action="store_true", help=force_help)
    fc.set_defaults(func=_cmd_forecast)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        # every output is written under a temporary name and renamed only when complete,
        # so an interruption leaves no partial file behind
        print(f"skgranular {args.command}: interrupted; no partial output written", file=sys.stderr)
        return 130
    except _FILE_ERRORS as exc:
        # readers turn malformed files into ValueErrors naming the file; EOFError,
        # KeyError, zipfile.BadZipFile and pickle.UnpicklingError are a safety net
        message = str(exc)
        if not isinstance(exc, (ValueError, TypeError, RuntimeError, OSError)):
            message = f"{type(exc).__name__}: {message}"
        print(f"skgranular {args.command}: error: {_one_line(message)}", file=sys.stderr)
        return 2


def _one_line(message: str) -> str:
    return " ".join(part.strip() for part in message.splitlines() if part.strip())


_FILE_ERRORS = (
    ValueError,
    TypeError,
    RuntimeError,
    OSError,
    EOFError,
    KeyError,
    zipfile.BadZipFile,
    pickle.UnpicklingError,
)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
