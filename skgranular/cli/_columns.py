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


def physical_summary(traj) -> str:
    return f"{traj.to_physical().summary()}; front at h = {FRONT_THRESHOLD:g} h0"


def ensemble_forecast(forecaster, config, args: argparse.Namespace):
    """``--ensemble N``: N members like the model, refitted on its training data with
    centres of their own, rolled out from ``config``."""
    from sklearn.base import clone

    from skgranular.forecasting.ensemble import MAX_MEMBERS, CollapseEnsemble

    if not 1 <= args.ensemble <= MAX_MEMBERS:
        raise ValueError(
            f"--ensemble must be a number of members from 1 to {MAX_MEMBERS} (each refits the "
            f"model), got {args.ensemble}."
        )
    trajectories = getattr(forecaster, "training_trajectories_", None)
    if not trajectories:
        raise ValueError(
            f"--ensemble refits the model's members on its training data, and {args.model!r} "
            "holds none (a model fitted on site rows or wrapping a fitted pipeline)."
        )
    ensemble = CollapseEnsemble(clone(forecaster), n_members=args.ensemble, random_state=0)
    [forecast] = ensemble.fit(trajectories).predict([config])
    return forecast


def ensemble_summary(forecast, column) -> str:
    """Median and 90 % band of the members' runout and stop time, in metres and seconds
    for a physical column."""
    import numpy as np

    length = 1.0 if column is None else column.length_scale
    time = 1.0 if column is None else column.time_scale
    unit, second = ("", "") if column is None else (" m", " s")
    # a positive scale commutes with quantiles: the bands in scaled units, then scaled
    lo, hi = np.array(forecast.quantity_band("runout_distance", 0.9)) * length
    text = (
        f"ensemble of {forecast.n_members} members ({len(forecast.failed)} failed, left out): "
        f"runout {np.median(forecast.runout_distances()) * length:.3g}{unit}, "
        f"90 % band {lo:.3g}-{hi:.3g}{unit}"
    )
    stops = forecast.stopping_times()
    at_rest = stops[np.isfinite(stops)] * time
    if at_rest.size:
        lo, hi = np.array(forecast.quantity_band("stopping_time", 0.9)) * time
        text += (
            f"; stops at {np.median(at_rest):.3g}{second} (90 % band {lo:.3g}-{hi:.3g}{second}, "
            f"{at_rest.size} of {stops.size} members at rest)"
        )
    else:
        text += "; no member comes to rest"
    return text


HEIGHT_HELP = (
    "initial column height in metres: a physical column (with --width and, optionally, "
    "--friction and --gravity); results are then reported in metres and seconds and a "
    ".csv output is written in s, m, m, m/s"
)


def add_physical_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--width", type=float, help="initial column width in metres (--height)")
    parser.add_argument(
        "--friction",
        type=float,
        nargs=2,
        metavar=("PHI", "DELTA"),
        help="internal and basal friction angles in degrees, DELTA < PHI (default 27.4 22)",
    )
    parser.add_argument("--gravity", type=float, help="g in m/s^2 (default 9.81)")
