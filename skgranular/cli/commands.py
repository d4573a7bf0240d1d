"""What each subcommand of ``skgranular`` does, given its parsed arguments; each returns
the exit code."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from skgranular.cli._columns import (
    column_from_args,
    ensemble_forecast,
    ensemble_summary,
    physical_summary,
    with_training_material,
)
from skgranular.cli._interrupt import checkpoint
from skgranular.core.defaults import FRONT_THRESHOLD

# Nothing numerical is imported here at module level: each command imports what it needs,
# so that parsing (``--help``, a bad flag) imports no scikit-learn, scipy or matplotlib.

FORCE_HINT = "use --force"


def _load_model(path: str):
    """The fitted forecaster in the model file ``path``, checked: a file that is not a
    model is a one-line ValueError naming it; an older skgranular's model a warning.

    Both formats load: npz files, which run no code, and pickles (the model files of
    skgranular 0.1, and ``fit --format pickle``), which run the code they hold, as
    ``forecast --model`` always has: the command line's user names the file to trust.
    """
    from skgranular.forecasting import CollapseForecaster
    from skgranular.forecasting.averaging import AveragedForecaster
    from skgranular.forecasting.persistence import is_pickle, load_model
    from skgranular.forecasting.regimes import TwoGridForecaster

    if not os.path.isfile(path):
        raise ValueError(
            f"--model {path!r} " + ("is not a file." if os.path.exists(path) else "does not exist.")
        )
    if os.path.getsize(path) == 0:
        raise ValueError(f"--model {path!r} is empty (0 bytes); write one with 'skgranular fit'.")
    pickled = is_pickle(path)
    try:
        model = load_model(path, allow_pickle=pickled)
    except ValueError as exc:
        raise ValueError(f"--model: {exc}") from None
    if not isinstance(model, (CollapseForecaster, TwoGridForecaster, AveragedForecaster)):
        raise ValueError(
            f"--model {path!r} holds a {type(model).__module__}.{type(model).__qualname__}, "
            "not a CollapseForecaster written by 'skgranular fit' (or a TwoGridForecaster "
            "or an AveragedForecaster of fit_recipe)."
        )
    if getattr(model, "fit_mode_", "configurations") == "rows":
        raise ValueError(
            f"--model {path!r} holds a CollapseForecaster fitted on site rows (row mode): it "
            "predicts one step of given rows, not a collapse; fit one on configurations with "
            "'skgranular fit'."
        )
    return model


@contextlib.contextmanager
def _model_in_use(path: str):
    """Turn what a damaged model raises when it is used (an attribute, a key or an entry of
    its fitted state missing, a step not fitted) into a one-line error naming its file."""
    from sklearn.exceptions import NotFittedError

    try:
        yield
    except (AttributeError, KeyError, IndexError, NotFittedError) as exc:
        problem = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise ValueError(
            f"--model {path!r} holds a damaged or incomplete model: using it failed with "
            f"{problem}; refit it with 'skgranular fit'."
        ) from None


def _check_aspect_ratios(flag: str, values) -> None:
    """Refuse an aspect ratio (or a width) that is not a positive finite number, naming
    the flag (the forecaster would name its ``X[k]``, the solver its ``aspect_ratio=``,
    which the command line has not); None, a flag not given, passes."""
    import math

    for value in values or ():
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{flag} must be a positive finite number, got {value!r}.")


def _check_outputs(args: argparse.Namespace, figure: bool = True, kind: str = "profiles") -> None:
    """Refuse bad or existing output paths before any work: suffixes the writers do not
    write, two outputs at one path, an existing file without ``--force``."""
    import os

    from skgranular._atomic import check_destination, check_writable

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
        try:
            check_destination(path, args.force, hint=FORCE_HINT)
            check_writable(path)  # a folder that takes no file: refused before the work
        except (ValueError, OSError) as exc:
            raise type(exc)(f"{flag}: {exc}") from None


def _check_folder(flag: str, path: str | None) -> None:
    """Refuse a folder option that cannot be a folder, before any work: a path that exists
    and is not a folder, or one inside a file (the folder is created if missing)."""
    import os
    import tempfile

    if path is None:
        return
    full = os.path.abspath(path)
    if os.path.lexists(full) and not os.path.isdir(full):
        raise ValueError(
            f"{flag} {path!r} exists and is not a folder: give a folder (created if missing)."
        )
    parent = os.path.dirname(full)
    while not os.path.lexists(parent) and os.path.dirname(parent) != parent:
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ValueError(
            f"{flag} {path!r} is inside {parent!r}, which is not a folder: give a folder "
            "(created if missing)."
        )
    # the folder, or the nearest one that exists, must take new entries (not read-only,
    # not /proc): refused here, before the work, not as an OSError of its first write
    where = full if os.path.isdir(full) else parent
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".skgranular-check-", dir=where))
    except OSError as exc:
        raise ValueError(
            f"{flag} {path!r}: the folder {where!r} takes no new file or folder "
            f"({exc.strerror or exc}); give a folder you can write to."
        ) from None


def _wrote(args: argparse.Namespace, path: str, existed: bool) -> None:
    if not args.quiet:
        print(f"wrote {path}" + (" (replaced the old file)" if existed else ""))


def _write(traj, args: argparse.Namespace, title: str) -> None:
    """Write a trajectory to ``--output`` (.npz or .csv) and a figure to ``--figure``,
    each atomically, at exactly the paths given."""
    import os
    import textwrap
    import warnings

    from skgranular._atomic import atomic_path

    checkpoint()
    if args.output:
        from skgranular.io import save_profiles

        existed = os.path.lexists(args.output)
        units = "physical" if "physical_column" in traj.settings else "scaled"
        save_profiles(traj, args.output, overwrite=args.force, units=units)
        _wrote(args, args.output, existed)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        from skgranular.plotting import plot_profiles

        checkpoint()
        status = traj.rollout_status
        with warnings.catch_warnings():  # the command has said the rollout failed
            warnings.simplefilter("ignore", UserWarning)
            ax = plot_profiles(traj.to_physical() if "physical_column" in traj.settings else traj)
        if not status.ok:  # the last profile is where the rollout stopped, not a deposit
            title += f" (rollout failed: {status.cause})"
        # a long title (a physical column's) wrapped within the figure, not cut at its edges
        ax.set_title(textwrap.fill(title, 70), fontsize="medium")
        ax.figure.tight_layout()
        existed = os.path.lexists(args.figure)
        try:
            with atomic_path(args.figure, args.force, hint=FORCE_HINT) as tmp:
                ax.figure.savefig(tmp, dpi=120)
        finally:  # main() called in a loop keeps no figure open
            import matplotlib.pyplot as plt

            plt.close(ax.figure)
        _wrote(args, args.figure, existed)


#: The solver's arguments that ``simulate`` sets from a flag, by the name its errors use.
SOLVER_FLAGS = {"dx": "--dx", "output_interval": "--output-interval", "t_end": "--t-end"}


def _name_the_solver_flags(message: str) -> str:
    """The solver's error with the flags of the arguments it names (``dx=0.005 is too
    coarse ...`` gains ``(dx is --dx)``): the command line has no ``dx=``."""
    import re

    named = [
        f"{name} is {flag}"
        for name, flag in SOLVER_FLAGS.items()
        if re.search(rf"(?<![\w.-]){name}=", message) and flag not in message
    ]
    return message + (f" ({', '.join(named)})" if named else "")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from skgranular.core.quantities import runout_distance, stopping_time
    from skgranular.solver import simulate_collapse

    column = column_from_args(args)
    # named as the flags, not as simulate_collapse's aspect_ratio= and column_width=
    _check_aspect_ratios("--aspect-ratio", [args.aspect_ratio] if column is None else [])
    _check_aspect_ratios("--column-width", [args.column_width] if column is None else [])
    _check_outputs(args)
    checkpoint()

    kwargs = {"dx": args.dx, "t_end": args.t_end, "output_interval": args.output_interval}
    try:
        if column is not None:
            traj = simulate_collapse(column=column, **kwargs)
        elif args.aspect_ratio is not None:
            traj = simulate_collapse(args.aspect_ratio, **kwargs)
        else:
            traj = simulate_collapse(column_width=args.column_width, **kwargs)
    except ValueError as exc:
        raise ValueError(_name_the_solver_flags(str(exc))) from None
    if not args.quiet and column is not None:
        print(f"simulated {column}: {traj.n_times} profiles; {physical_summary(traj)}")
    elif not args.quiet:
        # the stop time as the physical summary reads it (PhysicalTrajectory.summary),
        # beside the solver's own rest, at which every cell has stopped
        stop = stopping_time(traj)
        rest = "not at rest" if stop is None else f"stops at t = {stop:.4g}"
        if traj.t_rest is not None:
            rest += f" (the solver at rest at t = {traj.t_rest:.4g})"
        print(
            f"simulated A = {traj.aspect_ratio:.4g} (L = {traj.column_width:.4g}; scaled units "
            "of eq. 3): "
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
    _check_folder("--output-dir", args.output_dir)
    _check_folder("--memory", args.memory)
    from skgranular._progress import terminal_verbose
    from skgranular.experiments import reproduce

    checkpoint()
    results = reproduce(
        full=args.full,
        output_dir=args.output_dir,
        memory=args.memory,
        log=_log(args),
        overwrite=args.force,
        # a bar on a terminal, nothing when standard error is redirected or --quiet
        verbose=terminal_verbose(args.quiet),
    )
    if not args.quiet:
        from skgranular.experiments import results_table

        print(results_table(results))
        print(f"figures and tables in {args.output_dir}")
    return 0


def _material(args: argparse.Namespace) -> dict:
    """``fit --h0 H0 [H0 ...] [--friction PHI DELTA] [--gravity G]``: the scaling of the dimensional
    profiles of ``--trajectories``.  Refused without them, as ``simulate`` and ``forecast``
    refuse ``--friction`` and ``--gravity`` without ``--height``: ``--aspect-ratios`` are
    simulated in the scaled units of eq. 3, where the angles and g play no part."""
    given, flags = {}, []
    if args.h0 is not None:
        flags.append("--h0 " + " ".join(f"{h:g}" for h in args.h0))
    if args.friction is not None:
        given.update(
            internal_friction_angle=args.friction[0], basal_friction_angle=args.friction[1]
        )
        flags.append(f"--friction {args.friction[0]:g} {args.friction[1]:g}")
    if args.gravity is not None:
        given["g"] = args.gravity
        flags.append(f"--gravity {args.gravity:g}")
    if flags and not args.trajectories:
        verb = "scales" if len(flags) == 1 else "scale"
        raise ValueError(
            f"{', '.join(flags)} {verb} the dimensional profiles of --trajectories, and none "
            "are given: --aspect-ratios are simulated in the scaled units of eq. 3."
        )
    if given and args.h0 is None:
        verb = "scales" if len(flags) == 1 else "scale"
        raise ValueError(f"{' and '.join(flags)} {verb} dimensional profiles: give --h0 too.")
    return given


def _warn_if_not_scaled(path: str, traj) -> None:
    """Without ``--h0`` a file is read in the model's units, where a column starts 1 high
    (``h / h0``): a first profile far from that (``0.2``, a CSV in metres) is warned of,
    as ``load_profiles`` warns of an ``h0`` in other units than the file's."""
    import warnings

    from skgranular.io._profile_files import records_scaled_units
    from skgranular.io.profiles import H0_SLACK

    tallest = float(traj.h[0].max())
    if not 1.0 / H0_SLACK <= tallest <= H0_SLACK and not records_scaled_units(path):
        warnings.warn(
            f"--trajectories {path!r} is read in the model's units (no --h0), where a column "
            f"starts 1 high, and its first profile's tallest height is {tallest:.6g}: if the "
            "file is in metres, give --h0, the column's initial height (and --friction and "
            "--gravity of its material).",
            UserWarning,
            stacklevel=2,
        )


def _warn_if_given_twice(path: str, seen: dict) -> None:
    """A file given twice to ``--trajectories`` (by any path to it, links included) counts
    as two training columns of one width: the fit merges their duplicate rows, but
    ``forecast --ensemble`` refuses the model.  Warned of; ``seen`` maps the files read so
    far to the path given."""
    import os
    import warnings

    try:
        status = os.stat(path)
        key = (status.st_dev, status.st_ino)
    except OSError:  # the reader names a missing file
        key = os.path.realpath(path)
    if key in seen:
        again = "given twice" if seen[key] == path else f"the file {seen[key]!r} given before"
        warnings.warn(
            f"--trajectories {path!r} is {again}: it counts as a second training column of "
            "the same width, and forecast --ensemble refuses such a model; give each file "
            "once.",
            UserWarning,
            stacklevel=2,
        )
    seen.setdefault(key, path)


def _scaling_flags_of(path: str) -> str | None:
    """``--h0 H0 --friction PHI DELTA [--gravity G]`` of the column that the CSV in metres
    at ``path`` records (``save_profiles(units="physical")``), which scale it; None for
    another file, or one whose record does not read."""
    from skgranular.io._profile_files import (
        CSV_MARKER,
        PHYSICAL_UNITS,
        recorded_column,
        second_line,
    )

    if not path.lower().endswith(".csv"):
        return None
    try:
        second = second_line(path)
        if not (second.startswith(CSV_MARKER) and PHYSICAL_UNITS in second):
            return None
        record = recorded_column(path, second)
        values = [
            float(record[k])
            for k in ("height", "internal_friction_angle", "basal_friction_angle", "g")
        ]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    h0, phi, delta, g = (f"{v:.15g}" for v in values)
    flags = f"--h0 {h0} --friction {phi} {delta}"
    return flags if values[3] == 9.81 else f"{flags} --gravity {g}"  # --gravity's default


def _configuration_defaults(framework: str) -> dict:
    """The default configuration's values for its framework, the paper's for the others."""
    from skgranular.core.defaults import PAPER_PIPELINE, PIPELINE_DEFAULTS

    return PIPELINE_DEFAULTS if framework == PIPELINE_DEFAULTS["framework"] else PAPER_PIPELINE


def _regression_options(args: argparse.Namespace) -> dict:
    """``fit``'s epsilon, centres and ridge: those given, else the framework's defaults."""
    defaults = _configuration_defaults(args.framework)
    given = {
        "epsilon": args.epsilon,
        "n_centers": args.n_centers,
        "alpha": args.alpha,
        "center_selection": args.centers,
    }
    return {k: defaults[k] if v is None else v for k, v in given.items()}


def _fit_radius(args: argparse.Namespace):
    if args.radius is not None:
        return args.radius
    return _configuration_defaults(args.framework)["framework_params"].get("radius", 1)


def _name_the_flag(message: str, args: argparse.Namespace) -> str:
    """A fit's error that names ``dx=`` or ``dt=`` says which flag set it: the stencil's
    dx and dt are --dx and --dt, the solver's cell size --solver-dx, told apart by the
    value the message quotes (both named when it quotes neither)."""
    import re

    flags = {
        "dx": (
            ("the stencil's dx", "--dx", args.dx),
            ("the solver's dx", "--solver-dx", args.solver_dx),
        ),
        "dt": (("the stencil's dt", "--dt", args.dt),),
    }
    for name, candidates in flags.items():
        if f" {name}=" not in f" {message}" or any(flag in message for _, flag, _ in candidates):
            continue
        quoted = [
            (what, flag)
            for what, flag, value in candidates
            if re.search(rf"\b{name}={re.escape(repr(value))}(?![\d.eE])", message)
        ]
        quoted = quoted or [(what, flag) for what, flag, _ in candidates]
        message += " (" + ", ".join(f"{what} is {flag}" for what, flag in quoted) + ")"
    return message


def _cmd_fit(args: argparse.Namespace) -> int:
    import warnings

    if not (args.trajectories or args.aspect_ratios):
        raise ValueError("give --aspect-ratios or --trajectories to learn from")
    _check_aspect_ratios("--aspect-ratios", args.aspect_ratios)
    material = _material(args)
    _check_folder("--memory", args.memory)

    from skgranular.forecasting import CollapseForecaster, rbf_pipeline
    from skgranular.forecasting.persistence import save_model
    from skgranular.io import load_profiles

    _check_outputs(args, figure=False, kind="model")
    checkpoint()
    pipe = rbf_pipeline(args.framework, args.dx, args.dt, **_regression_options(args))
    pipe[0].set_params(radius=_fit_radius(args))
    configs = []
    paths = args.trajectories or []
    heights = [None] * len(paths) if args.h0 is None else list(args.h0)
    if len(heights) == 1:
        heights *= len(paths)
    if len(heights) != len(paths):
        raise ValueError(
            f"--h0 gives {len(heights)} heights for {len(paths)} --trajectories files: give "
            "one for every file or one per file, in their order."
        )
    log = _log(args)
    # the readers' and the fit's warnings are lines of the command's own on stderr, with
    # --quiet too ("nothing but warnings and errors"), and before an error they led to;
    # not Python warnings with a source line
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            seen: dict[str, str] = {}
            for path, h0 in zip(paths, heights, strict=True):
                _warn_if_given_twice(path, seen)
                try:
                    configs.append(load_profiles(path, h0=h0, **material))
                except ValueError as exc:
                    message = f"--trajectories: {exc}"
                    flags = _scaling_flags_of(path)
                    if flags is not None and "load it with" in message:
                        # the reader names load_profiles' h0= and angles: say the flags
                        message += f" For this file, on the command line: {flags}."
                    raise ValueError(message) from None
                if h0 is None:
                    _warn_if_not_scaled(path, configs[-1])
            configs += list(args.aspect_ratios or [])
            forecaster = CollapseForecaster(pipe, solver_dx=args.solver_dx, memory=args.memory)
            if log:
                log(f"fitting on {len(configs)} configuration(s) ...")
            try:
                forecaster.fit(configs)
            except ValueError as exc:
                raise ValueError(_name_the_flag(str(exc), args)) from None
        finally:
            for w in caught:
                print(f"skgranular fit: warning: {w.message}", file=sys.stderr)

    checkpoint()
    # --memory cached this fit's simulations; the model file does not carry the folder
    # (an npz model would not restore it: see load_model)
    forecaster.set_params(memory=None)
    try:
        save_model(forecaster, args.output, format=args.format, overwrite=args.force)
    except FileExistsError as exc:  # appeared since the check: the same hint
        raise FileExistsError(f"{exc} ({FORCE_HINT})") from None
    if log:
        log(f"{forecaster.n_training_rows_} rows collected; wrote {args.output}")
    return 0


def _cmd_forecast(args: argparse.Namespace) -> int:
    import warnings

    from skgranular.core.quantities import runout_distance

    column = column_from_args(args)
    _check_aspect_ratios("--aspect-ratio", [args.aspect_ratio] if column is None else [])
    _check_outputs(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster = _load_model(args.model)
    for w in caught:
        print(f"skgranular forecast: warning: {w.message}", file=sys.stderr)
    checkpoint()
    column, note = with_training_material(column, forecaster, args)
    if note and not args.quiet:
        print(note)
    config = column if column is not None else args.aspect_ratio
    name = str(column) if column is not None else f"A = {args.aspect_ratio:g}"
    averaged = getattr(forecaster, "members_", None)  # an AveragedForecaster's
    if args.ensemble is not None and averaged is not None:
        # the ensemble's members are refitted like the average's first member
        forecaster = averaged[0]
        if not args.quiet:
            print(
                f"the model averages {len(averaged)} members: the ensemble's members are "
                "refitted like its first"
            )
    two_grids = not hasattr(forecaster, "on_failure")  # two models, or an average of them
    if args.ensemble is not None and two_grids:
        # the members are refitted like the part that forecasts this column, on its data
        [part] = forecaster.models_for([config])
        forecaster = getattr(forecaster, f"{part}_")
        if not args.quiet:
            n = len(getattr(forecaster, "training_trajectories_", None) or [])
            print(
                f"the model's {part} part forecasts {name}: the ensemble's members are "
                f"refitted like it, on its {n} training columns"
            )
        two_grids = False
    if args.on_failure and not two_grids:
        forecaster.set_params(on_failure=args.on_failure)
    with warnings.catch_warnings(record=True) as caught, _model_in_use(args.model):
        warnings.simplefilter("always")
        if args.ensemble is not None:
            members = ensemble_forecast(forecaster, config, args)
            pred = members.mean_trajectory()
        else:
            [pred] = forecaster.predict([config], on_failure=args.on_failure or None)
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
        # with --ensemble the profile written and summarised is the members' mean, whose
        # runout is not the calibrated estimate above (the members' median, read as calibrated)
        what = "the members' mean profile" if args.ensemble is not None else "forecast"
        print(
            f"{what} {name}: {pred.n_times - 1} steps to t = {pred.t[-1]:.4g} (scaled), "
            f"{summary}, status: {status.cause}"
        )
    title = "Members' mean forecast" if args.ensemble is not None else "Forecast"
    _write(pred, args, f"{title} of {name}")
    return 0 if status.ok else 3
