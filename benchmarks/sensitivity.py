"""The paper's sensitivity sweeps (Figs. 5-6) for any framework and stencil radius.

A = 2, learned from A = 1.5 and 2.5: RMSE/h0 (eq. 18) against dx/l0 from 1/10 to 1/80
at dt/t_end = 1/400, and against dt/t_end from 1/100 to 1/600 at dx/l0 = 1/50, with
1e4 centres.  The issue's target: below 0.01 everywhere at dx/l0 <= 1/50 and
dt/t_end <= 1/250, no failed rollout, the error falling as dx and dt shrink.

    python benchmarks/sensitivity.py --framework conservative --radius auto \\
        --epsilon 10 --alpha 1e-4 --output sensitivity.json [--figures DIR]
"""

from __future__ import annotations

import argparse
import json

from skgranular.experiments import ExperimentSettings, sensitivity


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--framework", default="eulerian")
    parser.add_argument("--radius", default="1")
    parser.add_argument("--epsilon", type=float, default=10.0)
    parser.add_argument("--alpha", type=float, default=1e-4)
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--output", default="sensitivity.json")
    parser.add_argument("--figures", default=None)
    parser.add_argument("--memory", default=None)
    args = parser.parse_args()
    radius = args.radius if args.radius == "auto" else int(args.radius)
    settings = ExperimentSettings(dx=0.01, dt=0.005, n_centers=args.n_centers, solver_dx=0.005)
    params = {"epsilon": args.epsilon, "alpha": args.alpha}
    out = sensitivity(settings, params, args.memory, args.figures, args.framework, radius)
    with open(args.output, "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    for key, ratio in (("dx", "dx_over_l0"), ("dt", "dt_over_t_end")):
        for r in out[key]:
            rmse = "failed" if r["rmse"] is None else f"{r['rmse']:.4f}"
            print(
                f"{key} 1/{1 / r[ratio]:.0f}: RMSE/h0 {rmse}, radius {r['radius']}, "
                f"C = {r['courant_number']:.2f}, {r['rollout_status']}"
            )


if __name__ == "__main__":
    main()
