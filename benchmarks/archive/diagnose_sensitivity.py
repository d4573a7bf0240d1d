"""Where the error of a sensitivity forecast sits: error against time, fronts, the film.

Reads the A = 2 forecasts that ``python benchmarks/studies/sensitivity.py --tune
--save-forecasts DIR`` writes (one folder per sweep point, holding ``reference.npz``
and one ``<candidate>.npz`` per candidate) and prints, for each, the eq. 18 error, the
share of the squared error where the solver's height is below 0.02 (the film), and at
a few times the error of that time alone, the fronts (last point above 1e-2 and 1e-3)
of forecast and solver, and both masses::

    python benchmarks/archive/diagnose_sensitivity.py "DIR/dt_1-400" [eps10_alpha0.0001 ...]
"""

import argparse
import glob
import os

import numpy as np

from skgranular import CollapseTrajectory
from skgranular.metrics import reference_on

TIMES = (0.1, 0.25, 0.5, 1.0, 1.5, 1.95)


def front(x: np.ndarray, h: np.ndarray, threshold: float) -> float:
    wet = np.nonzero(h > threshold)[0]
    return float(x[wet[-1]]) if wet.size else 0.0


def diagnose(folder: str, name: str) -> None:
    ref = CollapseTrajectory.load(os.path.join(folder, "reference.npz"))
    pred = CollapseTrajectory.load(os.path.join(folder, name + ".npz"))
    R = reference_on(pred, ref)
    footprint = (R > 0).any(axis=0) | (pred.h > 0).any(axis=0)
    d = (pred.h - R)[:, footprint]
    film = R[:, footprint] < 0.02
    rmse = float(np.sqrt(np.mean(d[1:] ** 2)))
    share = float((d[1:] ** 2 * film[1:]).sum() / (d[1:] ** 2).sum())
    s = pred.settings
    print(f"{os.path.basename(folder)} {name} status={s['rollout_status']} "
          f"steps={pred.n_times - 1} radius={s['radius']} rmse={rmse:.4f} "
          f"film_share={share:.2f} held_from={s.get('held_from')}")  # fmt: skip
    for t in TIMES:
        n = int(np.argmin(np.abs(pred.t - t)))
        if abs(pred.t[n] - t) > s["dt"]:
            continue
        print(f"   t={pred.t[n]:.2f} rmse_t={np.sqrt(np.mean(d[n] ** 2)):.4f} "
              f"front(1e-2) {front(pred.x, pred.h[n], 1e-2):.3f}/{front(pred.x, R[n], 1e-2):.3f} "
              f"front(1e-3) {front(pred.x, pred.h[n], 1e-3):.3f}/{front(pred.x, R[n], 1e-3):.3f} "
              f"mass {pred.h[n].sum() * pred.dx:.4f}/{R[n].sum() * pred.dx:.4f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a sweep point's folder of saved forecasts (a glob)")
    parser.add_argument(
        "names", nargs="*", default=["eps10_alpha0.0001"], help="candidates (file stems)"
    )
    args = parser.parse_args()
    for folder in sorted(glob.glob(args.folder)):
        for name in args.names:
            if os.path.exists(os.path.join(folder, name + ".npz")):
                diagnose(folder, name)


if __name__ == "__main__":
    main()
