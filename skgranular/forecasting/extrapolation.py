"""Know when a forecast is guessing: the range a forecaster was trained on.

A learned one-step map is trustworthy near the states it was fitted on and nowhere
else.  :class:`TrainingRange` records two things at fit time and checks forecasts
against them:

* the *configurations*: the scaled widths ``L`` of the training columns (a physical
  column or an aspect ratio enters the model only through ``L``); a forecast of a
  column outside ``[min L, max L]`` is an extrapolation in the configuration;
* the *stencil states*: a random sample of the training site rows, in the
  regressor's input space (after the pipeline's scalers).  A visited state is *novel*
  when its distance to the nearest sampled training state exceeds the 99th percentile
  of the same distance for held-out training states; a forecast in which more than
  ``share`` of the visited states are novel has left the data.

Either finding is an :class:`ExtrapolationWarning` naming the range, raised by
:meth:`CollapseForecaster.predict <skgranular.CollapseForecaster.predict>`.

By construction about 1 % of training-like states count as novel; rollouts drift a
little off the training states even inside the range, so the default ``share`` of
0.1 sits above what forecasts inside the training range show (measured by
``python benchmarks/studies/extrapolation.py``, quoted in the user guide).  A rollout
drifts off its training states the more the less accurate the model, even on its own
training columns, while a physically consistent run does not: runs of the calibrated
solver visit 0.1-4 % novel states of a recipe model whose own rollouts, 0.1-0.4 off the
data, visit 57-90 % (``python benchmarks/studies/new_material.py``).
:func:`~skgranular.fit_recipe` therefore sets the share of the model it returns from the
forecasts its folds validated.

Examples
--------
>>> import numpy as np
>>> from skgranular.forecasting.extrapolation import TrainingRange
>>> rng = np.random.default_rng(0)
>>> known = TrainingRange.from_rows(np.array([0.33, 1.0]), rng.normal(size=(2000, 3)))
>>> known.configuration_problem(0.5) is None
True
>>> print(known.configuration_problem(0.2))
its scaled width L = 0.2 is outside the training range L in [0.33, 1] (A in [0.501, 1.52])
>>> bool(known.novel_share(rng.normal(size=(1000, 3))) < 0.05)   # like the training states
True
>>> known.novel_share(rng.normal(size=(1000, 3)) + 5)   # far from all of them
1.0
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree
from sklearn.base import clone

from skgranular._validation import check_real
from skgranular.core.scaling import aspect_ratio_from_width
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import ExtrapolationWarning  # noqa: F401 (its skgranular 0.1 path)
from skgranular.metrics import data_rmse

if TYPE_CHECKING:
    from sklearn.pipeline import Pipeline

    from skgranular.learning.frameworks.base import StencilFramework

__all__ = [
    "CURVE_POINTS",
    "ERROR_KEY",
    "NOVELTY_KEY",
    "TrainingRange",
    "check_error_tolerance",
    "compared_frames",
    "error_curve",
    "forecast_error_message",
    "forecast_novelty",
    "one_step_error",
    "tolerance_at",
    "tolerance_for",
]

#: Training states kept as the reference of novelty, and held out to set its threshold.
REFERENCE_ROWS = 4000
#: Visited states checked per forecast (a random sample when there are more).
CHECKED_ROWS = 20_000
#: Quantile of the held-out training states' distances that sets the novelty threshold.
NOVELTY_QUANTILE = 0.99
#: Where a forecast records the share of its visited states that are novel (a forecast
#: by a forecaster with a training range and an ``extrapolation_share``).
NOVELTY_KEY = "novel_share"
#: Where a forecast of a trajectory given with its frames records its eq. 18 error against
#: them (a forecast by a forecaster with an ``error_tolerance``).
ERROR_KEY = "data_rmse"


class TrainingRange:
    """What a forecaster was trained on: column widths and a sample of stencil states.

    Build it with :meth:`from_rows`.  The parameters are kept as attributes of the
    same names (arrays of floats).

    Parameters
    ----------
    widths : ndarray
        Scaled widths ``L`` of the training columns.
    reference : ndarray of shape (n_reference, n_features)
        Sampled training states, in the regressor's input space.
    threshold : float
        Distance beyond which a state counts as novel.
    aspect_ratios : ndarray or None, default=None
        The training columns' own aspect ratios, which the range reports (a column's
        ``A`` depends on its material's friction angles as well as on ``L``); None: the
        ``A`` of the package's default angles (a model file of an earlier version).

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.extrapolation import TrainingRange
    >>> known = TrainingRange.from_rows(np.array([0.5, 1.0]), np.zeros((100, 2)))
    >>> known.configuration_problem(0.75) is None, known.novel_share(np.ones((10, 2)))
    (True, 1.0)
    """

    def __init__(
        self,
        widths: np.ndarray,
        reference: np.ndarray,
        threshold: float,
        aspect_ratios: np.ndarray | None = None,
    ) -> None:
        self.widths = np.asarray(widths, dtype=float)
        self.reference = np.asarray(reference, dtype=float)
        self.threshold = float(threshold)
        self.aspect_ratios = None if aspect_ratios is None else np.asarray(aspect_ratios, float)
        self._tree = None

    @classmethod
    def from_rows(
        cls,
        widths: np.ndarray,
        states: np.ndarray,
        random_state: int = 0,
        aspect_ratios: np.ndarray | None = None,
    ) -> TrainingRange:
        """Record the widths (and the columns' aspect ratios) and sample the states (rows
        in the regressor's input space).

        Half of a random sample of at most ``2 * REFERENCE_ROWS`` states is kept as the
        reference, the other half sets the threshold: the 99th percentile of its
        distances to the reference.

        Parameters
        ----------
        widths : ndarray
            Scaled widths ``L`` of the training columns.
        states : ndarray of shape (n_states, n_features)
            Training states, in the regressor's input space.
        random_state : int, default=0
            Seed of the sample.
        aspect_ratios : ndarray, optional
            The training columns' own aspect ratios.

        Returns
        -------
        TrainingRange

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular.forecasting.extrapolation import TrainingRange
        >>> states = np.random.default_rng(0).normal(size=(400, 2))
        >>> known = TrainingRange.from_rows(np.array([0.5, 1.0]), states)
        >>> known.reference.shape, bool(known.threshold > 0)
        ((200, 2), True)
        """
        states = np.asarray(states, dtype=float)
        rng = np.random.default_rng(random_state)
        order = rng.permutation(states.shape[0])[: 2 * REFERENCE_ROWS]
        half = max(1, order.size // 2)
        reference, held_out = states[order[:half]], states[order[half:]]
        if held_out.shape[0] == 0:
            return cls(widths, reference, 0.0, aspect_ratios)
        distances = cKDTree(reference).query(held_out)[0]
        threshold = float(np.quantile(distances, NOVELTY_QUANTILE))
        return cls(widths, reference, threshold, aspect_ratios)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_tree"] = None  # rebuilt on demand: a model file keeps only the sample
        return state

    def configuration_problem(self, column_width: float) -> str | None:
        """Why a column of this scaled width is outside the training range, or None.

        Parameters
        ----------
        column_width : float
            A column's scaled width ``L``.

        Returns
        -------
        str or None
            The range in ``L`` and in ``A`` it lies outside of, or None within it.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular.forecasting.extrapolation import TrainingRange
        >>> known = TrainingRange(np.array([0.5, 1.0]), np.zeros((1, 2)), 0.1)
        >>> known.configuration_problem(0.75) is None
        True
        >>> known.configuration_problem(2.0)  # doctest: +ELLIPSIS
        'its scaled width L = 2 is outside the training range L in [0.5, 1] (A in ...)'
        """
        lo, hi = float(self.widths.min()), float(self.widths.max())
        if lo <= column_width <= hi:
            return None
        known = getattr(self, "aspect_ratios", None)  # None in older model files
        if known is not None and known.size:
            # the columns' own: a material of other friction angles has other A at one L
            a_lo, a_hi = float(known.min()), float(known.max())
        else:
            a_lo, a_hi = aspect_ratio_from_width(hi), aspect_ratio_from_width(lo)
        return (
            f"its scaled width L = {column_width:.3g} is outside the training range "
            f"L in [{lo:.3g}, {hi:.3g}] (A in [{a_lo:.3g}, {a_hi:.3g}])"
        )

    def novel_share(self, states: np.ndarray, random_state: int = 0) -> float:
        """Share of ``states`` (rows in the regressor's input space) farther from every
        sampled training state than the threshold.

        Parameters
        ----------
        states : ndarray of shape (n_states, n_features)
            Rows in the regressor's input space; a random ``CHECKED_ROWS`` of them when
            there are more.
        random_state : int, default=0
            Seed of that sample.

        Returns
        -------
        float
            In [0, 1]; 0 for no states.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular.forecasting.extrapolation import TrainingRange
        >>> known = TrainingRange(np.array([0.5, 1.0]), np.zeros((1, 2)), 0.1)
        >>> known.novel_share(np.array([[0.0, 0.05], [1.0, 0.0]]))
        0.5
        """
        states = np.asarray(states, dtype=float)
        if states.shape[0] == 0:
            return 0.0
        if states.shape[0] > CHECKED_ROWS:
            pick = np.random.default_rng(random_state).choice(states.shape[0], CHECKED_ROWS)
            states = states[pick]
        if self._tree is None:
            self._tree = cKDTree(self.reference)
        distances = self._tree.query(states)[0]
        return float(np.mean(distances > self.threshold))


def training_range(pipe, trajectories, rows: np.ndarray) -> TrainingRange:
    """The range of a pipeline fitted on ``rows`` collected from ``trajectories``."""
    states = pipe[:-1].transform(rows)
    ratios = [getattr(t, "aspect_ratio", None) for t in trajectories]
    return TrainingRange.from_rows(
        np.array([t.column_width for t in trajectories]),
        states,
        # columns that do not all know their A are reported in the default angles' A
        aspect_ratios=None if any(a is None for a in ratios) else np.array(ratios, float),
    )


def one_step_error(pipe: Pipeline, trajectory: CollapseTrajectory) -> float | None:
    """The fitted pipeline's relative one-step error on a trajectory's own steps.

    Every step of the trajectory (resampled to the framework's ``dt``, on its grid) is a
    site row and its target, as :meth:`~skgranular.learning.frameworks.StencilFramework.collect`
    makes them; the error is the RMS of the first target's residual (a height, or the
    conservative framework's face flux) over the wet sites, over the RMS of that
    quantity itself: the whole face flux, not the correction a ``flux_baseline`` leaves
    to the model (with a baseline close to the data that correction is mostly noise,
    and the ratio near one for every material).
    A material the map did not learn moves otherwise from the same states, which the
    states' novelty does not see and this does.

    Parameters
    ----------
    pipe : Pipeline
        Fitted; its first step is the framework.
    trajectory : CollapseTrajectory
        The steps to predict.

    Returns
    -------
    float or None
        None for a trajectory of one profile, or without wet sites or flux.

    Examples
    --------
    >>> from skgranular import CollapseForecaster, simulate_collapse
    >>> from skgranular.forecasting.extrapolation import one_step_error
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, epsilon=30, n_centers=500)
    >>> forecaster = CollapseForecaster(pipe).fit([0.5, 1.5])
    >>> run = simulate_collapse(1.0, dx=0.01, output_interval=0.02)
    >>> bool(0.0 < one_step_error(forecaster.pipeline_, run) < 1.0)
    True
    """
    framework = pipe[0]
    if trajectory.n_times < 2:
        return None
    rows, targets, _ = framework.collect([trajectory])
    wet = framework._wet_sites(rows)
    if not wet.any():
        return None
    truth = targets[wet, 0]
    residual = pipe.predict(rows[wet])[:, 0] - truth
    whole = _whole_targets(framework, trajectory, targets)[wet, 0]
    scale = float(np.sqrt(np.mean(whole**2)))
    return float(np.sqrt(np.mean(residual**2)) / scale) if scale > 0 else None


def _whole_targets(framework, trajectory, targets: np.ndarray) -> np.ndarray:
    """The targets of a trajectory's rows without the framework's flux baseline: the
    whole face flux, of which a baseline leaves the model a correction."""
    if getattr(framework, "flux_baseline", "none") == "none":
        return targets
    plain = clone(framework).set_params(flux_baseline="none", radius=framework.stencil_radius())
    return plain.collect([trajectory])[1]


def forecast_novelty(
    known: TrainingRange,
    pipe: Pipeline,
    framework: StencilFramework,
    forecast: CollapseTrajectory,
) -> float | None:
    """The share of the stencil states a forecast visited (its wet sites' rows, in the
    regressor's input space) that are novel to ``known``.

    Parameters
    ----------
    known : TrainingRange
        The forecaster's training range.
    pipe : Pipeline
        Fitted; all but its last step map site rows to the regressor's input space.
    framework : StencilFramework
        The pipeline's framework, whose site rows the forecast is read in.
    forecast : CollapseTrajectory
        The forecast.

    Returns
    -------
    float or None
        :meth:`TrainingRange.novel_share` of the visited states; None when it visited
        none.

    Examples
    --------
    >>> from skgranular import CollapseForecaster
    >>> from skgranular.forecasting.extrapolation import forecast_novelty
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("eulerian", dx=0.04, dt=0.02, epsilon=30, n_centers=300)
    >>> forecaster = CollapseForecaster(pipe, solver_dx=0.02).fit([0.5, 1.5])
    >>> [forecast] = forecaster.predict([1.0], on_failure="flag")
    >>> share = forecast_novelty(forecaster.training_range_, forecaster.pipeline_,
    ...                          forecaster.pipeline_[0], forecast)
    >>> 0.0 <= share < 0.5
    True
    """
    visited = framework.visited_rows(forecast)
    if not visited.shape[0]:
        return None
    return known.novel_share(pipe[:-1].transform(visited))


def extrapolation_messages(
    known: TrainingRange,
    pipe,
    framework,
    column_width: float,
    label: str,
    forecast,
    share: float,
    novel: float | None = None,
) -> list[str]:
    """Messages of the :class:`ExtrapolationWarning` a forecast deserves, if any
    (``novel``: its :func:`forecast_novelty`, computed here when not given)."""
    messages = []
    problem = known.configuration_problem(column_width)
    if problem is not None:
        messages.append(f"forecast of {label} extrapolates: {problem}.")
    if novel is None:
        novel = forecast_novelty(known, pipe, framework, forecast)
    if novel is not None and novel > share:
        messages.append(
            f"forecast of {label} left the training data: {novel:.0%} of the stencil "
            f"states it visited are farther from every training state than "
            f"{NOVELTY_QUANTILE:.0%} of the training states are (extrapolation_share="
            f"{share:g})."
        )
    return messages


def compared_frames(forecast: CollapseTrajectory, data: CollapseTrajectory, end=None):
    """The data a forecast is checked against, and the time the comparison ends.

    The data themselves, compared as :func:`~skgranular.metrics.data_rmse` compares
    them: to their last frame, the forecast's last profile standing after it ends, and
    to the forecast's end when they are known to be at rest before it (their deposit
    then stands).  With ``end``, their frames up to it alone, as a record stopped then
    would hold them (not known to be at rest): a partial record."""
    if end is None or float(end) >= float(data.t[-1]):
        last = float(data.t[-1])
        if data.t_rest is not None:
            last = max(last, float(forecast.t[-1]))
        return data, last
    slack = 1e-9 * float(data.t[-1] - data.t[0])  # round-off, at any origin of time
    keep = max(2, int(np.searchsorted(data.t, float(end) + slack, side="right")))
    cut = CollapseTrajectory(
        t=data.t[:keep],
        x=data.x,
        h=data.h[:keep],
        u=data.u[:keep],
        column_width=data.column_width,
        settings=dict(data.settings),
    )
    return cut, float(cut.t[-1])


def tolerance_at(tolerance, time: float) -> float:
    """An ``error_tolerance`` for a comparison that ends at ``time``: the number itself,
    or a curve ``(times, tolerances)`` read there (linearly between its times, its first
    and last values before and after them)."""
    if isinstance(tolerance, numbers.Real):
        return float(tolerance)
    times, values = (np.asarray(row, dtype=float) for row in tolerance)
    return float(np.interp(time, times, values))


#: How many times up to which :func:`error_curve` compares a forecast with its data.
CURVE_POINTS = 16


def error_curve(forecast, data, n_points: int = CURVE_POINTS) -> tuple[tuple, tuple]:
    """The eq. 18 error of a forecast against its data compared up to each of
    ``n_points`` of the data's frames and over the whole comparison
    (:func:`compared_frames`): ``(times, errors)``, the times at which the comparisons
    end, increasing.  What a partial record ending there would err by; the last entry
    is the error of the whole record.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.extrapolation import error_curve
    >>> data = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05)
    >>> other = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05,
    ...                           inertial_friction=0.5)
    >>> times, errors = error_curve(other, data, n_points=4)
    >>> len(times), bool(times[-1] == other.t[-1])   # the whole record: held to its end
    (5, True)
    """
    whole, end = compared_frames(forecast, data)
    last = data.n_times - 2  # the last frame is the whole record's
    points = sorted({int(i) for i in np.linspace(2, last, n_points).round() if 2 <= i <= last})
    times, errors = [], []
    for i in points:
        cut, at = compared_frames(forecast, data, float(data.t[i]))
        times.append(at)
        errors.append(data_rmse(forecast, cut))
    times.append(end)
    errors.append(data_rmse(forecast, whole))
    return tuple(times), tuple(errors)


def tolerance_for(tolerance, data: CollapseTrajectory, end: float) -> float:
    """The ``error_tolerance`` a comparison with ``data`` ending at ``end`` is held to: a
    curve's last value for data known to be at rest (a whole record, however soon it
    ends), else the curve where the comparison ends (:func:`tolerance_at`)."""
    return tolerance_at(tolerance, math.inf if data.t_rest is not None else end)


def check_error_tolerance(tolerance) -> None:
    """Raise a ``ValueError`` (or ``TypeError``) naming ``error_tolerance`` unless it is
    None, a positive number, or a curve: two rows of as many finite values, increasing
    times and positive tolerances."""
    if tolerance is None or isinstance(tolerance, (numbers.Real, str)):
        if tolerance is not None:
            check_real(tolerance, "error_tolerance")
        return
    try:
        curve = np.asarray(tolerance, dtype=float)
    except (TypeError, ValueError):
        curve = None
    if (
        curve is None
        or curve.ndim != 2
        or curve.shape[0] != 2
        or curve.shape[1] < 1
        or not np.isfinite(curve).all()
        or np.any(np.diff(curve[0]) <= 0)
        or np.any(curve[1] <= 0)
    ):
        raise ValueError(
            "error_tolerance must be None, a positive number or a curve (times, "
            "tolerances) of increasing finite times and positive finite tolerances, got "
            f"{tolerance!r}."
        )


def forecast_error_message(forecast: CollapseTrajectory, data, tolerance, label: str) -> str | None:
    """Check a forecast against the frames of the trajectory it started from.

    When the configuration a forecast started from is a trajectory of more than one
    profile, its frames are what the material did.  The forecast's eq. 18 error against
    them (:func:`~skgranular.metrics.data_rmse`, on their bins and frames, the
    forecast's last profile standing after it ends: :func:`compared_frames`) is
    recorded in
    ``forecast.settings["data_rmse"]`` (:data:`ERROR_KEY`), and above ``tolerance`` it
    says the data move unlike the material the model learned (or lie where it was not
    validated).  Unlike the one-step error (``material_tolerance``), which compares one
    step from the data's own states, this compares the whole rollout: the place where a
    material's difference accumulates.

    Parameters
    ----------
    forecast : CollapseTrajectory
        The forecast, in the units of ``data``.
    data : CollapseTrajectory, PhysicalColumn or float
        The configuration it started from; only a trajectory with frames is checked.
    tolerance : float, (times, tolerances) or None
        The largest error that does not warn, or a curve of it against the time the
        comparison ends (a partial record is compared over its frames alone, and the
        early motion errs otherwise than a whole collapse: :func:`tolerance_at`), read
        where the data's frames end, or at its last time for data known to be at rest
        (a whole record, however soon it ends); None records the error and checks
        nothing.
    label : str
        The configuration's name in the message.

    Returns
    -------
    str or None
        The message of the :class:`ExtrapolationWarning` the forecast deserves, or None
        (also for a failed rollout, which says so itself, and for data of one profile).

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.extrapolation import forecast_error_message
    >>> data = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05)
    >>> other = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05,
    ...                           inertial_friction=0.5)   # another material
    >>> forecast_error_message(data, data, 0.01, "A = 1") is None
    True
    >>> print(forecast_error_message(other, data, 0.01, "A = 1"))
    ... # doctest: +ELLIPSIS, +NORMALIZE_WHITESPACE
    the forecast of A = 1 differs from its data by RMSE/h0 0.0915 (eq. 18 on their bins
    and frames, their deposit held to t = 7.15), above error_tolerance, 0.01: the data
    collapse otherwise ...
    >>> round(other.settings["data_rmse"], 4)
    0.0915
    """
    if not isinstance(data, CollapseTrajectory) or data.n_times < 2:
        return None
    if not forecast.rollout_status.ok:
        return None
    compared, end = compared_frames(forecast, data)
    if compared.n_times < 2:
        return None
    error = data_rmse(forecast, compared)
    forecast.settings[ERROR_KEY] = error
    if tolerance is None:
        return None
    # a record known to be at rest is a whole one: held to the whole records' tolerance
    # (a curve's last), however soon it ends; another, to the curve where it ends
    whole = data.t_rest is not None
    limit = tolerance_for(tolerance, data, end)
    if not error > limit:
        return None
    compared_as = (
        f"their deposit held to t = {end:.3g}" if whole and end > float(data.t[-1])
        else f"to t = {end:.3g}"
    )  # fmt: skip
    where = "" if isinstance(tolerance, numbers.Real) else (
        " for a whole record" if whole else f" for a record to t = {end:.3g}"
    )  # fmt: skip
    return (
        f"the forecast of {label} differs from its data by RMSE/h0 {error:.3g} (eq. 18 on "
        f"their bins and frames, {compared_as}), above error_tolerance{where}, {limit:.3g}: "
        "the data collapse otherwise than the material learned from, or the column lies "
        "where the model was not validated; the forecast is the training material's "
        "collapse of this column."
    )
