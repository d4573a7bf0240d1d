"""Benchmark: one collapse to rest on 3000 cells, compiled against numpy.

Target (issue 2; the README's "Speed and memory" table of the two engines comes from
this script): the compiled solver takes a column of A = 1 on 3000 cells to rest in
under 1 s.  Baseline, in the same run: the solver's plain-numpy twin on the same case.
Reports wall times (median of repeats), cell updates per second and the speed-up.

    python benchmarks/bench_solver.py [--repeats 5] [--aspect-ratio 1.0] [--cells 3000]
"""

from __future__ import annotations

import argparse

from _common import median_time, report_target

from skgranular import simulate_collapse
from skgranular.core.defaults import DOMAIN_PAD_CELLS, default_domain_length
from skgranular.core.scaling import column_width_from_aspect_ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--aspect-ratio", type=float, default=1.0)
    parser.add_argument("--cells", type=int, default=3000)
    parser.add_argument("--numpy-repeats", type=int, default=2)
    args = parser.parse_args()

    width = column_width_from_aspect_ratio(args.aspect_ratio)
    # the default domain is default_domain_length(L, dx) = (its length at dx = 0) + pad * dx;
    # pick dx so that it holds `cells` cells
    dx = default_domain_length(width, 0.0) / (args.cells - DOMAIN_PAD_CELLS)
    simulate_collapse(column_width=width, dx=0.05)  # compile (or load the cache) once

    def run(engine: str, repeats: int):
        return median_time(
            lambda: simulate_collapse(column_width=width, dx=dx, engine=engine), repeats
        )

    t_fast, traj = run("compiled", args.repeats)
    t_ref, _ = run("numpy", args.numpy_repeats)
    n_cells = traj.settings["n_cells"]
    n_steps = traj.settings["n_steps"]
    updates = n_cells * n_steps
    print(f"case: A = {args.aspect_ratio:g} (L = {width:.4f}), {n_cells} cells, dx = {dx:.3g}")
    print(f"      to rest at t = {traj.t_rest:.4g} in {n_steps} steps ({traj.n_times} outputs)")
    print(
        f"compiled kernel: median {t_fast:.3f} s of {args.repeats}, "
        f"{updates / t_fast:.3g} cell-updates/s"
    )
    print(
        f"numpy reference: median {t_ref:.3f} s of {args.numpy_repeats}, "
        f"{updates / t_ref:.3g} cell-updates/s"
    )
    print(f"speed-up: {t_ref / t_fast:.1f}x")
    report_target(f"compiled, {n_cells} cells, to rest in under 1 s", t_fast < 1)


if __name__ == "__main__":
    main()
