"""The ``skgranular`` command line (also ``python -m skgranular``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .solver import simulate_collapse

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
    if args.output:
        traj.save(args.output)
        if not args.quiet:
            print(f"wrote {args.output}")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        from .plotting import plot_profiles

        ax = plot_profiles(traj)
        ax.set_title(f"Collapse of a column, A = {traj.aspect_ratio:.3g}")
        ax.figure.tight_layout()
        ax.figure.savefig(args.figure, dpi=120)
        if not args.quiet:
            print(f"wrote {args.figure}")
    return 0


def _parser() -> argparse.ArgumentParser:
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
    sim.add_argument("--output", help="write the trajectory to this .npz file")
    sim.add_argument("--figure", help="write a figure of the profiles to this file (.png, .pdf)")
    sim.add_argument("--quiet", action="store_true", help="print nothing but errors")
    sim.set_defaults(func=_cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"skgranular {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
