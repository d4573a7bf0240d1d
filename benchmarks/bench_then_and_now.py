"""Benchmark: the accurate configuration's rollout at the code the issue measured, and now.

Issue 22 asked the accurate configuration (``ConservativeStencilTransformer(radius=3,
flux_baseline="rusanov")``, dx = 0.01, dt = 0.005, 1e4 random centres, epsilon 30, alpha
1e-2; 1.49 s a rollout of A = 1 when it was filed) to roll out ten times faster, at most
0.15 s.  ``bench_surrogate.py`` compares the default with that configuration *on today's
code*, which is faster too.  This script times the configuration on the code of the
commit before the issue's work (``--then``, checked out into a temporary folder with
``git worktree``) beside ``CollapseForecaster()``'s default on this checkout, each in a
fresh Python process with its kernels compiled and warm, in turns (``--rounds`` rounds,
``--repeats`` rollouts a round), trained on A = 0.5, 1.5; medians are quoted.

    python benchmarks/bench_then_and_now.py [--then REV] [--rounds 3] [--repeats 5]

Run it from a git checkout (it needs the history); the first round compiles numba's
kernels of the old code into its temporary folder.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import report_target

ROOT = Path(__file__).resolve().parents[1]
#: The commit before issue 22's first change (MultiquadricRBFRegressor(center_selection=)).
THEN = "f447697^"

CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from skgranular import CollapseForecaster
from skgranular.forecasting.forecaster import rbf_pipeline
which, repeats = sys.argv[1], int(sys.argv[2])
if which == "then":
    pipe = rbf_pipeline("conservative", 0.01, 0.005, 30.0, 10_000, 1e-2,
                        framework_params={"radius": 3, "flux_baseline": "rusanov"})
    forecaster = CollapseForecaster(pipe, solver_dx=0.005, extrapolation_share=None)
else:
    forecaster = CollapseForecaster(solver_dx=0.005, extrapolation_share=None)
forecaster.fit([0.5, 1.5])
forecaster.predict([1.0])  # compiled and warm
times = []
for _ in range(repeats):
    start = time.perf_counter()
    forecaster.predict([1.0])
    times.append(time.perf_counter() - start)
print(json.dumps(times))
"""


def timed(which: str, source: Path, repeats: int) -> list[float]:
    env = dict(os.environ, PYTHONPATH=str(source))
    out = subprocess.run(
        [sys.executable, "-c", CHILD, which, str(repeats)],
        env=env,
        cwd=source,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--then", default=THEN, help="the commit of the baseline")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "then"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old), args.then],
            check=True,
        )
        try:
            then, now = [], []
            for k in range(args.rounds):
                then += timed("then", old, args.repeats)
                now += timed("now", ROOT, args.repeats)
                print(f"round {k + 1}: then {statistics.median(then):.3f} s, "
                      f"now {statistics.median(now):.3f} s", flush=True)  # fmt: skip
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=True
            )
    t_then, t_now = statistics.median(then), statistics.median(now)
    print(f"the accurate configuration at {args.then}: {t_then:.3f} s a rollout of A = 1")
    print(f"CollapseForecaster()'s default now: {t_now:.3f} s ({t_then / t_now:.1f}x faster)")
    report_target("the default's rollout at most 0.15 s", t_now <= 0.15)
    report_target("ten times faster than the configuration at the issue's code",
                  t_then / t_now >= 10.0)  # fmt: skip


if __name__ == "__main__":
    main()
