"""How far from its training data does a forecast go?  The numbers behind the default
``extrapolation_share`` of :class:`skgranular.CollapseForecaster`.

Trains the default forecaster (``CollapseForecaster()``: the conservative framework,
radius 3, 1000 centres chosen by farthest-point sampling; the numbers the user guide
quotes were measured on the paper's Eulerian setup, the default then) on A = 0.5 and
1.5 and forecasts columns inside and outside that range; prints, for each, the share
of visited stencil states that are novel (see
:mod:`skgranular.forecasting.extrapolation`), whether the forecaster warns, the rollout
status and the RMSE/h0 of eq. 18.  Run by hand (about a minute): ``python
benchmarks/studies/extrapolation.py``; ``--quick`` uses a coarse grid.
"""

import argparse
import json
import warnings

from skgranular import CollapseForecaster
from skgranular.experiments import TRAIN
from skgranular.forecasting.extrapolation import ExtrapolationWarning
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.forecasting.rollout import framework_of


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--output", help="write the table as JSON here")
    args = parser.parse_args()
    if args.quick:
        pipe = rbf_pipeline(dx=0.04, dt=0.02, n_centers=1000)
        forecaster = CollapseForecaster(pipe, solver_dx=0.01, on_failure="flag")
    else:
        forecaster = CollapseForecaster(on_failure="flag")
    forecaster.fit(TRAIN)
    pipe = forecaster.pipeline_
    framework = framework_of(pipe)
    known = forecaster.training_range_
    rows = []
    print(f"{'A':>5} {'novel share':>11} {'warns':>6} {'RMSE/h0':>8}  status")
    for aspect in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 5.0):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            [forecast], [reference] = forecaster.forecast_with_reference([aspect])
        share = known.novel_share(pipe[:-1].transform(framework.visited_rows(forecast)))
        warned = any(issubclass(w.category, ExtrapolationWarning) for w in caught)
        from skgranular.metrics import rollout_rmse

        rmse = rollout_rmse(reference, forecast)
        status = forecast.settings["rollout_status"]
        rows.append({"aspect_ratio": aspect, "novel_share": share, "warns": warned,
                     "rmse": rmse, "status": status})  # fmt: skip
        print(f"{aspect:5g} {share:11.3f} {str(warned):>6} {rmse:8.4f}  {status}")
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
