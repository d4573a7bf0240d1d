"""The ``skgranular`` command line (also ``python -m skgranular``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


FORCE_HINT = "use --force"


def _check_outputs(args: argparse.Namespace, figure: bool = True, kind: str = "profiles") -> None:
    """Refuse bad or existing output paths before any work: suffixes the writers do not
    write, two outputs at one path, an existing file without ``--force``."""
    import os

    from ._atomic import check_destination

    outputs = [("--output", args.output)]
    if figure:
        outputs.append(("--figure", args.figure))
    outputs = [(flag, path) for flag, path in outputs if path]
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

    from ._atomic import atomic_path

    if args.output:
        from .io import save_profiles

        existed = os.path.lexists(args.output)
        save_profiles(traj, args.output, overwrite=args.force)
        _wrote(args, args.output, existed)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        from .plotting import plot_profiles

        ax = plot_profiles(traj)
        ax.set_title(title)
        ax.figure.tight_layout()
        existed = os.path.lexists(args.figure)
        with atomic_path(args.figure, args.force, hint=FORCE_HINT) as tmp:
            ax.figure.savefig(tmp, dpi=120)
        _wrote(args, args.figure, existed)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .solver import simulate_collapse

    _check_outputs(args)

    kwargs = {"dx": args.dx, "t_end": args.t_end, "output_interval": args.output_interval}
    if args.aspect_ratio is not None:
        traj = simulate_collapse(args.aspect_ratio, **kwargs)
    else:
        traj = simulate_collapse(column_width=args.column_width, **kwargs)
    if not args.quiet:
        rest = "not at rest" if traj.t_rest is None else f"at rest at t = {traj.t_rest:.4g}"
        print(
            f"simulated A = {traj.aspect_ratio:.4g} (L = {traj.column_width:.4g}): "
            f"{traj.n_times} profiles, {rest}, runout {traj.front_position()[-1]:.4g}, "
            f"{traj.settings['n_steps']} steps in {traj.settings['wall_time']:.3g} s"
        )
    _write(traj, args, f"Collapse of a column, A = {traj.aspect_ratio:.3g}")
    return 0


def _log(args):
    if args.quiet:
        return None
    return lambda message: print(message, flush=True)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments import reproduce

    results = reproduce(
        full=args.full,
        output_dir=args.output_dir,
        memory=args.memory,
        log=_log(args),
        overwrite=args.force,
    )
    if not args.quiet:
        from .experiments import results_table

        print(results_table(results))
        print(f"figures and tables in {args.output_dir}")
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    import warnings

    import joblib

    from ._atomic import atomic_path
    from .forecaster import CollapseForecaster, rbf_pipeline
    from .io import load_profiles

    _check_outputs(args, figure=False, kind="model")
    pipe = rbf_pipeline(args.framework, args.dx, args.dt, args.epsilon, args.n_centers, args.alpha)
    configs = [load_profiles(p, h0=args.h0) for p in args.trajectories or []]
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
    # the temporary file keeps the suffix, so joblib picks the same compression
    with atomic_path(args.output, args.force, hint=FORCE_HINT) as tmp:
        joblib.dump(forecaster, tmp)
    if log:
        log(f"{forecaster.n_training_rows_} rows collected; wrote {args.output}")
    return 0


def _cmd_forecast(args: argparse.Namespace) -> int:
    import joblib

    _check_outputs(args)
    forecaster = joblib.load(args.model)
    if args.on_failure:
        forecaster.set_params(on_failure=args.on_failure)
    [pred] = forecaster.predict([args.aspect_ratio])
    status = pred.settings["rollout_status"]
    if not args.quiet:
        print(
            f"forecast A = {args.aspect_ratio:g}: {pred.n_times} steps to t = {pred.t[-1]:.4g}, "
            f"runout {pred.front_position()[-1]:.4g}, status: {status}"
        )
    _write(pred, args, f"Forecast of A = {args.aspect_ratio:g}")
    return 0 if status == "ok" else 3


def _parser() -> argparse.ArgumentParser:
    from .defaults import PIPELINE_DEFAULTS as D
    from .frameworks import FRAMEWORKS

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
    sim.add_argument("--dx", type=float, default=0.005, help="cell size (default 0.005)")
    sim.add_argument("--t-end", type=float, default=None, help="final time (default: at rest)")
    sim.add_argument(
        "--output-interval", type=float, default=0.005, help="time between stored profiles"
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
    fit.add_argument("--framework", choices=sorted(FRAMEWORKS), default=D["framework"])
    fit.add_argument("--dx", type=float, default=D["dx"])
    fit.add_argument("--dt", type=float, default=D["dt"])
    fit.add_argument("--epsilon", type=float, default=D["epsilon"])
    fit.add_argument("--alpha", type=float, default=D["alpha"])
    fit.add_argument("--n-centers", type=int, default=D["n_centers"])
    fit.add_argument("--solver-dx", type=float, default=0.005)
    fit.add_argument("--memory", default=None, help=memory_help)
    fit.add_argument("--output", required=True, help="where to write the fitted model")
    fit.add_argument("--quiet", action="store_true", help="print nothing but errors")
    fit.add_argument("--force", action="store_true", help=force_help)
    fit.set_defaults(func=_cmd_fit)

    fc = sub.add_parser("forecast", help="forecast a new column with a fitted model")
    fc.add_argument(
        "--model",
        required=True,
        help="a model written by 'skgranular fit'; it is a pickle, and loading it runs the "
        "code it holds: load only files you trust",
    )
    fc.add_argument("--aspect-ratio", type=float, required=True)
    fc.add_argument("--on-failure", choices=["raise", "flag"], default=None)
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
    except (ValueError, TypeError, RuntimeError, OSError) as exc:
        print(f"skgranular {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
