"""The command line's physical columns and ensembles: ``--height --width --friction
--gravity`` to a :class:`~skgranular.PhysicalColumn`, and ``forecast --ensemble N``."""

from __future__ import annotations

import argparse

from skgranular.core.defaults import FRONT_THRESHOLD

__all__ = [
    "HEIGHT_HELP",
    "add_physical_arguments",
    "column_from_args",
    "ensemble_forecast",
    "ensemble_summary",
    "physical_summary",
]


def column_from_args(args: argparse.Namespace):
    """The physical column of ``--height --width [--friction PHI DELTA] [--gravity G]``,
    or None when the column is given otherwise."""
    from skgranular.core.physical import PhysicalColumn

    physical = {"--width": args.width, "--friction": args.friction, "--gravity": args.gravity}
    if args.height is None:
        given = [flag for flag, value in physical.items() if value is not None]
        if given:
            verb = "describes" if len(given) == 1 else "describe"
            raise ValueError(f"{', '.join(given)} {verb} a physical column: give --height too.")
        return None
    if args.width is None:
        raise ValueError("--height needs --width: the column's initial width in metres.")
    angles = {}
    if args.friction is not None:
        angles = dict(
            zip(("internal_friction_angle", "basal_friction_angle"), args.friction, strict=True)
        )
    gravity = {} if args.gravity is None else {"g": args.gravity}
    try:
        return PhysicalColumn(args.height, args.width, **angles, **gravity)
    except (TypeError, ValueError) as exc:
        names = {"height": "--height", "width": "--width", "g": "--gravity"}
        names |= {"internal_friction_angle": "--friction PHI", "basal_friction_angle":
                  "--friction DELTA"}  # fmt: skip
        message = str(exc)
        for name, flag in names.items():
            if message.startswith(name):
                message = f"{flag} ({name}){message[len(name) :]}"
                break
        raise ValueError(message) from None


def training_material(forecaster) -> tuple[float, float, float] | None:
    """``(phi, delta, g)`` that every training column of ``forecaster`` (of both parts of
    a two-grid model) records, or None: when some record none or they differ, or when the
    model learns in friction angles of its own (``friction_angles``: a column's angles
    then do not change its forecast in metres)."""
    from skgranular.core.physical import physical_column_of

    forecaster = (getattr(forecaster, "members_", None) or [forecaster])[0]  # an average's
    parts = [getattr(forecaster, name, None) for name in ("wide_", "narrow_")]
    parts = [p for p in parts if p is not None] or [forecaster]
    materials = set()
    for part in parts:
        if getattr(part, "friction_angles", None) is not None:
            return None
        for traj in getattr(part, "training_trajectories_", None) or [None]:
            column = None if traj is None else physical_column_of(traj)
            if column is None:
                return None
            materials.add(
                tuple(
                    round(float(v), 9)
                    for v in (column.internal_friction_angle, column.basal_friction_angle, column.g)
                )
            )
    return materials.pop() if len(materials) == 1 else None


def with_training_material(column, forecaster, args: argparse.Namespace):
    """``column`` in the angles (and g) of the model's training material when the command
    line gives none, with a line saying so; as it is otherwise."""
    from skgranular.core.physical import PhysicalColumn

    material = training_material(forecaster)
    if column is None or args.friction is not None or material is None:
        return column, None
    phi, delta, g = material
    g = g if args.gravity is None else column.g
    if (phi, delta, g) == (column.internal_friction_angle, column.basal_friction_angle, column.g):
        return column, None
    if args.gravity is None:
        note = (
            f"the model's training columns record phi = {phi:g} deg, delta = {delta:g} deg "
            f"and g = {g:g}: the column takes them (--friction, --gravity override)"
        )
    else:  # g is --gravity's, not one the training columns record
        note = (
            f"the model's training columns record phi = {phi:g} deg, delta = {delta:g} deg: "
            f"the column takes them (--friction overrides), with g = {g:g} of --gravity"
        )
    return PhysicalColumn(column.height, column.width, phi, delta, g), note


def physical_summary(traj) -> str:
    return f"{traj.to_physical().summary()}; front at h = {FRONT_THRESHOLD:g} h0"


def ensemble_forecast(forecaster, config, args: argparse.Namespace):
    """``--ensemble N``: N members like the model, refitted on its training data with
    centres of their own and calibrated (``interval="conformal"``), rolled out from
    ``config``."""
    from sklearn.base import clone

    from skgranular._progress import terminal_verbose
    from skgranular.forecasting.ensemble import MAX_MEMBERS, CollapseEnsemble

    if not 2 <= args.ensemble <= MAX_MEMBERS:
        raise ValueError(
            f"--ensemble must be a number of members from 2 to {MAX_MEMBERS} (each refits the "
            f"model, and each training column is left out of some), got {args.ensemble}."
        )
    trajectories = getattr(forecaster, "training_trajectories_", None)
    if not trajectories:
        raise ValueError(
            f"--ensemble refits the model's members on its training data, and {args.model!r} "
            "holds none (a model fitted on site rows or wrapping a fitted pipeline)."
        )
    if len(trajectories) < 2:
        raise ValueError(
            f"--ensemble calibrates its bands on the model's training columns, each left out "
            f"of some members: it needs two columns or more; {args.model!r} has "
            f"{len(trajectories)}."
        )
    ensemble = CollapseEnsemble(
        clone(forecaster),
        n_members=args.ensemble,
        random_state=0,
        interval="conformal",
        # a fold per member at most: --ensemble 2 calibrates on two folds, not an error
        calibration_folds=min(3, args.ensemble),
        verbose=terminal_verbose(args.quiet),
    )
    [forecast] = ensemble.fit(trajectories).predict([config])
    return forecast


def _interval(forecast, name: str, scale: float, unit: str) -> str:
    import numpy as np

    lo, hi = forecast.quantity_band(name, 0.9)
    if np.isnan(lo) or np.isnan(hi):
        return "no 90 % interval: no member has a value"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        sep = ", " if forecast.refusal is not None else ": "  # "unbounded, refused: ..."
        return f"90 % interval unbounded{sep}{forecast.why_unbounded(0.9)}"
    return f"90 % interval {lo * scale:.3g}-{hi * scale:.3g}{unit}"


def ensemble_summary(forecast, column) -> str:
    """The calibrated runout and stop time with their 90 % intervals (in metres and
    seconds for a physical column), and the members' uncalibrated spread."""
    import numpy as np

    length = 1.0 if column is None else column.length_scale
    time = 1.0 if column is None else column.time_scale
    unit, second = ("", "") if column is None else (" m", " s")
    cal = forecast.calibration
    text = (
        f"ensemble of {forecast.n_members + forecast.n_failed} members ({forecast.n_failed} "
        f"failed, left out), calibrated on {cal.n_columns} training columns: runout "
        f"{forecast.quantity_estimate('runout_distance') * length:.3g}{unit}"
        f"{' (front read within a cell)' if cal.quantity_definitions == 'interpolated' else ''}, "
        f"{_interval(forecast, 'runout_distance', length, unit)}"
    )
    stop = forecast.quantity_estimate("stopping_time")
    if np.isfinite(stop):
        text += (
            f"; stops at {stop * time:.3g}{second} "
            f"({_interval(forecast, 'stopping_time', time, second)})"
        )
    else:
        text += "; no member comes to rest"
    # a positive scale commutes with quantiles: the spread in scaled units, then scaled
    runouts = forecast.quantity(forecast._function("runout_distance"))  # as calibrated
    lo, hi = np.nanquantile(runouts, [0.05, 0.95]) * length
    return text + f"; the members' own runouts span {lo:.3g}-{hi:.3g}{unit} (not calibrated)"


HEIGHT_HELP = (
    "initial column height in metres: a physical column (with --width and, optionally, "
    "--friction and --gravity); results are then reported in metres and seconds and a "
    ".csv output is written in s, m, m, m/s"
)


def add_physical_arguments(parser: argparse.ArgumentParser, forecast: bool = False) -> None:
    """``--width``, ``--friction`` and ``--gravity``; with ``forecast``, whose defaults are
    those of the model's training material where it records one (see
    :func:`with_training_material`)."""
    parser.add_argument("--width", type=float, help="initial column width in metres (--height)")
    angles, gravity = "27.4 22", "9.81"
    if forecast:
        trained = "of the model's training columns when they all record one material"
        angles = f"those {trained}, else {angles}"
        gravity = f"that {trained} and --friction is not given, else {gravity}"
    parser.add_argument(
        "--friction",
        type=float,
        nargs=2,
        metavar=("PHI", "DELTA"),
        help=f"internal and basal friction angles in degrees, DELTA < PHI (default {angles})",
    )
    parser.add_argument("--gravity", type=float, help=f"g in m/s^2 (default {gravity})")
