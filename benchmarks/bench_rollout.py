"""Benchmark: one full Eulerian rollout next to the bundled solver.

Target (issue 4; the README's "Speed and memory" line of the rollout comes from this
script): one Eulerian rollout of A = 1 at the paper's setup takes under 2 s.  Baseline,
in the same run: the bundled solver on the same column.

The case: A = 1, dx = 0.01, dt = 0.005, 1e4 centres, trained on A = 0.5 and 1.5.  The
rollout runs from t = 0 to the training data's time to rest; the solver solves the
same column to rest at its default resolution (dx = 0.005) and at the framework's
(dx = 0.01).  Medians of repeats; the fit is timed once.  ``--beside`` also fits the
ablation's best configuration (the conservative framework correcting a Rusanov flux,
radius 3, epsilon 10, alpha 1e-2) and times the two rollouts in turns.

    python benchmarks/bench_rollout.py [--repeats 5] [--n-centers 10000] [--beside]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from _common import median_time, report_target

from skgranular import CollapseForecaster, IllConditionedWarning, simulate_collapse
from skgranular.experiments import TRAIN
from skgranular.forecasting.forecaster import rbf_pipeline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--beside", action="store_true", help="also the conservative r3 rollout")
    args = parser.parse_args()
    pipe = rbf_pipeline("eulerian", 0.01, 0.005, 10.0, args.n_centers, 1e-4)
    forecaster = CollapseForecaster(pipe)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        forecaster.fit(TRAIN)
    fit_time = time.perf_counter() - start
    forecaster.predict([1.0])  # warm the compiled kernels
    simulate_collapse(1.0, dx=0.05)

    t_roll, (pred,) = median_time(lambda: forecaster.predict([1.0]), args.repeats)
    t_solve, traj = median_time(lambda: simulate_collapse(1.0, dx=0.005), args.repeats)
    t_solve_c, traj_c = median_time(lambda: simulate_collapse(1.0, dx=0.01), args.repeats)
    print(
        f"fit on A = 0.5, 1.5: {forecaster.n_training_rows_} rows, "
        f"{args.n_centers} centres, {fit_time:.1f} s"
    )
    print(
        f"rollout A = 1: {pred.n_times - 1} steps of dt = 0.005 on {pred.x.size} points, "
        f"status {pred.settings['rollout_status']}"
    )
    print(f"{'':28s} {'median [s]':>10s}")
    print(f"{'data-driven rollout':28s} {t_roll:10.3f}")
    print(f"{'solver, dx = 0.005':28s} {t_solve:10.3f}   ({traj.settings['n_steps']} steps)")
    print(f"{'solver, dx = 0.01':28s} {t_solve_c:10.3f}   ({traj_c.settings['n_steps']} steps)")
    print(f"rollout / solver(0.005) = {t_roll / t_solve:.2f}")
    report_target("one rollout under 2 s", t_roll < 2)
    if args.beside:
        beside(forecaster, args)


def beside(paper, args) -> None:
    """The conservative r3 rollout and the paper's, timed in turns."""
    params = {"radius": 3}  # and the framework's default baseline, the Rusanov flux
    pipe = rbf_pipeline("conservative", 0.01, 0.005, 10.0, args.n_centers, 1e-2, params)
    best = CollapseForecaster(pipe)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        best.fit(TRAIN)
    best.predict([1.0])  # warm the compiled kernels of 14 features
    times = {"paper": [], "best": []}
    for _ in range(args.repeats):
        for name, f in (("paper", paper), ("best", best)):
            start = time.perf_counter()
            f.predict([1.0])
            times[name].append(time.perf_counter() - start)
    t_paper, t_best = (statistics.median(times[k]) for k in ("paper", "best"))
    print(
        f"in turns: paper {t_paper:.3f} s, conservative r3 {t_best:.3f} s, "
        f"ratio {t_best / t_paper:.2f}"
    )


if __name__ == "__main__":
    main()
