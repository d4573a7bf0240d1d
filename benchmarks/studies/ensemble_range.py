"""Does the ensemble's band widen where the model leaves its training range?

Eight members (Eulerian, dx = 0.02, dt = 0.01, 2000 centres, epsilon 10, alpha 1e-4)
trained on A = 0.5 and 1.5 forecast columns inside and outside that range; for each the
script prints how many members ran, and the mean and median width of the pointwise
90 % band over the footprint (h > 1e-2 in the members' mean, every step after the
first).  Run by hand (a few minutes): ``python benchmarks/studies/ensemble_range.py [--output
FILE.json]``.
"""

import argparse
import json
import warnings

import numpy as np

from skgranular import CollapseEnsemble, CollapseForecaster, RolloutError
from skgranular.experiments import TRAIN
from skgranular.forecasting.forecaster import rbf_pipeline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", help="write the table as JSON here")
    parser.add_argument("--members", type=int, default=8)
    args = parser.parse_args()
    member = CollapseForecaster(
        rbf_pipeline("eulerian", 0.02, 0.01, 10, 2000, 1e-4), solver_dx=0.01
    )
    ensemble = CollapseEnsemble(member, n_members=args.members, random_state=0).fit(TRAIN)
    rows = []
    print(f"{'A':>5} {'ran':>4} {'mean width':>10} {'median width':>12}")
    for aspect in (0.75, 1.0, 1.25, 2.0, 3.0, 5.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the failed members are counted below
            try:
                [forecast] = ensemble.predict([aspect])
            except RolloutError:
                rows.append({"aspect_ratio": aspect, "members_ran": 0})
                print(f"{aspect:5g} {0:4d}")
                continue
        lower, upper = forecast.band(0.9)
        footprint = forecast.mean[1:] > 1e-2
        width = (upper - lower)[1:][footprint]
        row = {
            "aspect_ratio": aspect,
            "members_ran": forecast.n_members,
            "mean_width": float(width.mean()),
            "median_width": float(np.median(width)),
        }
        rows.append(row)
        print(f"{aspect:5g} {forecast.n_members:4d} {row['mean_width']:10.4f} "
              f"{row['median_width']:12.4f}")  # fmt: skip
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
