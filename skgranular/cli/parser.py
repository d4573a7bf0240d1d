"""The argument parser of ``skgranular``: its subcommands, their flags and help."""

from __future__ import annotations

import argparse
import math
import re
import sys

from skgranular._version import __version__
from skgranular.cli._columns import (
    HEIGHT_HELP,
    add_physical_arguments,
)
from skgranular.cli.commands import (
    _cmd_fit,
    _cmd_forecast,
    _cmd_reproduce,
    _cmd_simulate,
)
from skgranular.core.defaults import PAPER_PIPELINE, PIPELINE_DEFAULTS

D = PIPELINE_DEFAULTS

# Parsing imports nothing numerical (``skgranular --help`` answers at once): the two lists
# below are those of skgranular.forecasting.persistence and skgranular.learning.frameworks,
# written out (tests/test_cli_startup.py checks they agree).

#: The model file formats, ``skgranular.forecasting.persistence.FORMATS``.
FORMATS = ("npz", "pickle")
#: The frameworks registered by skgranular itself, ``sorted(FRAMEWORKS)`` in a fresh process.
BUILTIN_FRAMEWORKS = ("conservative", "eulerian", "lagrangian")


def framework_choices() -> list[str]:
    """``fit --framework``'s choices: the registry, once imported (a framework registered
    by the caller, in this process, is a choice); until then skgranular's own frameworks,
    which are all a fresh process has."""
    registry = sys.modules.get("skgranular.learning.frameworks")
    if registry is None or not hasattr(registry, "FRAMEWORKS"):  # not imported, or still being
        return list(BUILTIN_FRAMEWORKS)
    return sorted(registry.FRAMEWORKS)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose every error is one line on stderr, ``skgranular fit: error:
    ...`` (exit status 2), and names a flag it does not know before anything else: a
    mistyped flag is the mistake, not the required flag it was meant to be."""

    #: The subcommands' parsers, by name (on the top-level parser).
    commands: dict[str, argparse.ArgumentParser] = {}
    _arg_strings: list[str] = []

    def parse_known_args(self, args=None, namespace=None):
        self._arg_strings = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def parse_args(self, args=None, namespace=None):
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:  # after the subcommand, its parser says so, as "skgranular fit"
            command = self.commands.get(getattr(parsed, "command", None), self)
            (self if self.unknown_flags() else command).error(
                f"unrecognized arguments: {' '.join(extras)}"
            )
        return parsed

    def error(self, message: str):
        unknown = self.unknown_flags()
        if unknown:
            message = f"unrecognized arguments: {' '.join(unknown)}"
            close = self.close_flag(unknown[0])
            if close:
                message += f" (did you mean {close}?)"
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")

    def known_flags(self) -> list[str]:
        return [flag for action in self._actions for flag in action.option_strings]

    def unknown_flags(self) -> list[str]:
        """The flags among the arguments last parsed that this parser does not know (up to
        the subcommand's name, for the top-level parser)."""
        known = self.known_flags()
        unknown = []
        for token in self._arg_strings:
            if token == "--" or token in self.commands:
                break
            flag = token.split("=", 1)[0]
            if not flag.startswith("-") or flag == "-" or _NUMBER.fullmatch(flag):
                continue  # a value
            if flag in known or (
                self.allow_abbrev
                and flag.startswith("--")
                and any(k.startswith(flag) for k in known)
            ):
                continue
            unknown.append(flag)
        return unknown

    def close_flag(self, flag: str) -> str | None:
        import difflib

        close = difflib.get_close_matches(flag, self.known_flags(), n=1, cutoff=0.75)
        return close[0] if close else None


_NUMBER = re.compile(r"-\d+(\.\d*)?([eE][-+]?\d+)?|-\.\d+([eE][-+]?\d+)?")


def _file(text: str) -> str:
    """A file option's path: not empty (an empty path names nothing, and would be skipped)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path names no file; give a file, got ''")
    return text


def _folder(text: str) -> str:
    """A folder option's path: not empty."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path names no folder; give a folder, got ''")
    return text


def _radius(text: str):
    """``--radius``: a positive integer or ``auto``."""
    if text == "auto":
        return text
    value = int(text) if text.isdigit() else 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer or 'auto', got {text!r}")
    return value


def _positive_int(text: str) -> int:
    """A count: a positive integer (checked when parsed, before any column is simulated)."""
    value = int(text) if text.isdigit() else 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _finite(text: str, allowed, what: str) -> float:
    """A finite number ``allowed`` takes, or an error saying it must be ``what``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and allowed(value)):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    """A size or a shape parameter: a positive finite number."""
    return _finite(text, lambda v: v > 0, "a positive finite number")


def _nonnegative_float(text: str) -> float:
    """A regularisation: a finite number at least 0."""
    return _finite(text, lambda v: v >= 0, "a finite number at least 0")


def _parser() -> argparse.ArgumentParser:
    memory_help = "folder to cache simulations in (it holds pickles: use one only you write to)"
    force_help = "replace output files that already exist (without it they are an error)"
    parser = _Parser(
        prog="skgranular", description="Data-driven modelling of granular column collapse."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate one collapse with the bundled solver")
    which = sim.add_mutually_exclusive_group(required=True)
    which.add_argument("--aspect-ratio", type=float, help="initial aspect ratio A = h0 / l0")
    which.add_argument("--column-width", type=float, help="initial width L in scaled units")
    which.add_argument("--height", type=float, help=HEIGHT_HELP)
    add_physical_arguments(sim)
    scaled = "in the scaled units of eq. 3, also for a physical column"
    sim.add_argument(
        "--dx", type=_positive_float, default=0.005, help=f"cell size {scaled} (default 0.005)"
    )
    sim.add_argument(
        "--t-end",
        type=_positive_float,
        default=None,
        help=f"final time {scaled} (default: at rest)",
    )
    sim.add_argument(
        "--output-interval",
        type=_positive_float,
        default=0.005,
        help=f"time between stored profiles {scaled} (default 0.005)",
    )
    sim.add_argument("--output", type=_file, help="write the trajectory to this .npz or .csv file")
    sim.add_argument(
        "--figure", type=_file, help="write a figure of the profiles to this file (.png, .pdf)"
    )
    sim.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    sim.add_argument("--force", action="store_true", help=force_help)
    sim.set_defaults(func=_cmd_simulate)

    rep = sub.add_parser("reproduce", help="reproduce the paper's experiments (Figs. 3-6)")
    rep.add_argument(
        "--full", action="store_true", help="the paper's sizes (minutes) instead of quick mode"
    )
    rep.add_argument(
        "--output-dir",
        type=_folder,
        default="paper-results",
        help="folder for the figures and tables, created if missing (default %(default)s)",
    )
    rep.add_argument("--memory", type=_folder, default=None, help=memory_help)
    rep.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    rep.add_argument("--force", action="store_true", help=force_help)
    rep.set_defaults(func=_cmd_reproduce)

    fit = sub.add_parser("fit", help="fit a forecaster and save it as a model file")
    fit.add_argument("--aspect-ratios", type=float, nargs="+", help="columns to simulate")
    fit.add_argument(
        "--trajectories",
        type=_file,
        nargs="+",
        help="profiles to learn from: .npz trajectories or .csv/.npz profiles",
    )
    fit.add_argument(
        "--h0",
        type=float,
        nargs="+",
        default=None,
        help="initial column height of the dimensional profiles of --trajectories "
        "(scaled by eq. 3): one for every file, or one per file in their order",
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
    fit.add_argument(
        "--framework",
        choices=framework_choices(),
        default=D["framework"],
        help="the stencil framework (default %(default)s: the conservative framework "
        "correcting a Rusanov flux); --radius, --epsilon, --alpha, --n-centers and "
        "--centers default to the values of the default configuration for it, and to "
        "the paper pipeline's for the others",
    )
    in_scaled = "in the scaled units of eq. 3, also with --h0"
    fit.add_argument(
        "--dx",
        type=_positive_float,
        default=D["dx"],
        help=f"stencil spacing {in_scaled} (default %(default)s)",
    )
    fit.add_argument(
        "--dt",
        type=_positive_float,
        default=D["dt"],
        help=f"time step {in_scaled} (default %(default)s)",
    )
    fit.add_argument(
        "--radius",
        type=_radius,
        default=None,
        help="stencil half-width: an integer, or 'auto' (from the data's Courant number); "
        f"default {D['framework_params']['radius']} for {D['framework']}, 1 for the others",
    )
    fit.add_argument(
        "--epsilon",
        type=_positive_float,
        default=None,
        help=f"default {D['epsilon']:g} for {D['framework']}, "
        f"{PAPER_PIPELINE['epsilon']:g} for the others",
    )
    fit.add_argument(
        "--alpha",
        type=_nonnegative_float,
        default=None,
        help=f"default {D['alpha']:g} for {D['framework']}, "
        f"{PAPER_PIPELINE['alpha']:g} for the others",
    )
    fit.add_argument(
        "--n-centers",
        type=_positive_int,
        default=None,
        help=f"default {D['n_centers']} for {D['framework']}, "
        f"{PAPER_PIPELINE['n_centers']} for the others",
    )
    fit.add_argument(
        "--centers",
        choices=("random", "kmeans", "farthest"),
        default=None,
        help="how the centres are picked from the training rows; default "
        f"{D['center_selection']} for {D['framework']}, {PAPER_PIPELINE['center_selection']} "
        "for the others",
    )
    fit.add_argument(
        "--solver-dx",
        type=_positive_float,
        default=0.005,
        help="the solver's cell size in the scaled units of eq. 3, for the columns it "
        "simulates (--aspect-ratios); it runs at the smaller of this and --dx "
        "(default %(default)s)",
    )
    fit.add_argument("--memory", type=_folder, default=None, help=memory_help)
    fit.add_argument("--output", type=_file, required=True, help="where to write the fitted model")
    fit.add_argument(
        "--format",
        choices=FORMATS,
        default="npz",
        help="model file format: npz (arrays and JSON; loading it runs no code, the default) "
        "or pickle (loading it runs the code it holds)",
    )
    fit.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    fit.add_argument("--force", action="store_true", help=force_help)
    fit.set_defaults(func=_cmd_fit)

    fc = sub.add_parser("forecast", help="forecast a new column with a fitted model")
    fc.add_argument(
        "--model",
        type=_file,
        required=True,
        help="a model written by 'skgranular fit': the npz format, which runs no code when "
        "loaded, or a pickle (--format pickle, and skgranular 0.1's model files), which runs "
        "the code it holds: load only pickles you trust (a file that does not hold a model, "
        "or holds one of a newer format, is refused)",
    )
    column = fc.add_mutually_exclusive_group(required=True)
    column.add_argument("--aspect-ratio", type=float, help="initial aspect ratio A = h0 / l0")
    column.add_argument("--height", type=float, help=HEIGHT_HELP)
    add_physical_arguments(fc, forecast=True)
    fc.add_argument(
        "--on-failure",
        choices=["raise", "flag"],
        default=None,
        help="a rollout that goes wrong (NaN, negative heights, mass drift, runaway growth): "
        "raise an error naming the step and the cause (exit status 2), or flag it and keep "
        "the good steps (written to --output and --figure; exit status 3) (default: the "
        "model's own setting)",
    )
    fc.add_argument(
        "--ensemble",
        type=int,
        metavar="N",
        help="also refit N members like the model (like the part that forecasts the column, "
        "for a two-grid model), each with centres of its own and some "
        "training columns left out, on its training data, and print calibrated 90 %% "
        "intervals of the runout and stop time (conformal, from the left-out columns: "
        "unbounded with fewer than 9 columns); --output and --figure get the members' mean",
    )
    fc.add_argument("--output", type=_file, help="write the forecast to this .npz or .csv file")
    fc.add_argument("--figure", type=_file, help="write a figure of the forecast profiles")
    fc.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    fc.add_argument("--force", action="store_true", help=force_help)
    fc.set_defaults(func=_cmd_forecast)
    parser.commands = {"simulate": sim, "reproduce": rep, "fit": fit, "forecast": fc}
    return parser
