"""Benchmark: one collapse to rest on 3000 cells (issue 2's target: under 1 s).

Runs the compiled kernel and its plain-numpy twin side by side on the same case and
reports wall times (median of repeats) and cell updates per second.

    python benchmarks/bench_solver.py [--repeats 5] [--aspect-ratio 1.0] [--cells 3000]
"""

from __future__ import annotations

import argparse
import statistics
import time

from skgranular import simulate_collapse
from skgranular.defaults import DOMAIN_PAD_CELLS, default_domain_length
from skgranular.scaling import column_width_from_aspect_ratio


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
        times, traj = [], None
        for _ in range(repeats):
            start = time.perf_counter()
            traj = simulate_collapse(column_width=width, dx=dx, engine=engine)
            times.append(time.perf_counter() - start)
        return statistics.median(times), traj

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
    print(f"speed-up: {t_ref / t_fast:.1f}x; target under 1 s: {'met' if t_fast < 1 else 'MISSED'}")


if __name__ == "__main__":
    main()
