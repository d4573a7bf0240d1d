"""CollapseEnsemble: forecasters fitted on independent centre draws, their spread a band.

Each member is a clone of one :class:`~skgranular.CollapseForecaster` whose
``random_state`` parameters (which draw the RBF centres from the training rows) get
integers of their own, optionally fitted on a bootstrap resample of the training
configurations.  A forecast of the ensemble is an :class:`EnsembleForecast`: the
members' trajectories on one grid, the pointwise mean and quantiles of ``h(x, t)``,
and the spread of the engineering quantities of :mod:`skgranular.core.quantities`.
"""

from __future__ import annotations

import math
import numbers
import re
import time
import warnings
from collections.abc import Mapping

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, clone
from sklearn.utils import check_random_state, check_X_y, resample
from sklearn.utils.validation import check_is_fitted

from skgranular._progress import Progress
from skgranular._validation import check_choice
from skgranular.core.base import RolloutStatus
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import (
    ExtrapolationWarning,
    RolloutError,
    RolloutWarning,
    ShortReferenceWarning,
    UnresolvedColumnError,
    warn,
)
from skgranular.forecasting.configurations import (
    check_configurations,
    configuration_label,
    solve_configurations,
)
from skgranular.forecasting.conformal import (
    CALIBRATED_QUANTITIES,
    PAIRINGS,
    WET_HEIGHT,
    ConformalCalibration,
    spread_of,
)
from skgranular.forecasting.ensemble_forecast import EnsembleForecast, failure_refusal
from skgranular.forecasting.extrapolation import TrainingRange
from skgranular.forecasting.forecaster import (
    CollapseForecaster,
    _copy_feature_names,
    _refuse_configurations,
    _reported,
    _rollouts_together,
    default_pipeline,
    explicit_defaults,
    model_width,
    rbf_pipeline,
    row_score,
)
from skgranular.forecasting.rollout import framework_of
from skgranular.metrics import reference_on, rollout_rmse, score_forecasts

__all__ = ["CollapseEnsemble"]

_SEED_MAX = np.iinfo(np.int32).max
#: Most members an ensemble fits: each is a whole forecaster's fit (an RBF system of its
#: ``n_centers``) and a rollout of every configuration it forecasts.
MAX_MEMBERS = 1000
#: Most probe columns a ``pairing="fold-pooled"`` calibration forecasts with every member
#: (:meth:`CollapseEnsemble._probes`), to measure how independently its folds err.
MAX_PROBES = 6


#: Whether the members of an ensemble in one process roll out together
#: (:func:`_members_forecasts`; the same forecasts); False rolls them out one by one.
ROLL_OUT_TOGETHER = True


def member_seeds(template, n_members: int, rng: np.random.RandomState) -> list[dict]:
    """Distinct integers, drawn from ``rng``, for every ``random_state`` parameter of
    each of ``n_members`` clones of ``template`` (an ensemble's or an average's members).
    """
    names = sorted(k for k in template.get_params(deep=True) if k.endswith("random_state"))
    seeds = rng.randint(_SEED_MAX, size=(int(n_members), len(names)))
    while np.unique(seeds).size < seeds.size:  # a collision: about 1 in 1e7 for 20
        seeds = rng.randint(_SEED_MAX, size=seeds.shape)
    return [dict(zip(names, map(int, row), strict=True)) for row in seeds]


def _member_forecasts(member, configs):
    """``member.predict`` flagging failures, with the warnings it raised (which would
    stay in a joblib worker process) for the caller to raise."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecasts = member.predict(configs, on_failure="flag")
    return forecasts, [(w.category, str(w.message)) for w in caught]


class _NotForecast:
    """What stands for a member's forecast of a column it cannot forecast at all (its
    ``predict`` refuses it as narrower than one of its cells,
    :class:`~skgranular.exceptions.UnresolvedColumnError`): a failed rollout, so that
    the column scores as a failure of that member instead of stopping the calibration."""

    def __init__(self, reason: str) -> None:
        self.rollout_status = RolloutStatus(f"not forecast: {reason}", 0)


def _calibration_forecasts(members, configs, n_jobs=None):
    """:func:`_members_forecasts` of the calibration's columns and probes, where a column
    a member refuses as unresolved is a :class:`_NotForecast` of it (any other error is
    raised): the members from the first that refused one are then rolled out one
    configuration at a time, in this process."""
    done = 0
    try:
        for result in _members_forecasts(members, configs, n_jobs):
            done += 1
            yield result
        return
    except UnresolvedColumnError:
        pass  # the members from the one that refused, one configuration at a time
    for member, member_configs in zip(members[done:], configs[done:], strict=True):
        forecasts, caught = [], []
        for config in member_configs:
            try:
                result = _member_forecasts(member, [config])
            except UnresolvedColumnError as exc:
                forecasts.append(_NotForecast(str(exc)))
                continue
            [forecast], found = result
            forecasts.append(forecast)
            caught.extend(found)
        yield forecasts, caught


def _members_forecasts(members, configs, n_jobs=None):
    """:func:`_member_forecasts` of every member and its list of configurations
    (``configs[m]``), in joblib's workers (as they come back); in this process, with
    ``n_jobs`` None or 1, the members' rollouts run together
    (:func:`~skgranular.forecasting.rollout.roll_out_together`: the compiled steps of all
    members in one call, a thread per member), with the same forecasts and warnings as
    one by one."""
    if not ROLL_OUT_TOGETHER or n_jobs not in (None, 1) or any(m._row_mode() for m in members):
        return Parallel(n_jobs=n_jobs, return_as="generator")(
            delayed(_member_forecasts)(m, c) for m, c in zip(members, configs, strict=True)
        )
    plans, caught = [], []
    for member, member_configs in zip(members, configs, strict=True):
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always")
            member._check_params()
            plans.append(member._rollout_jobs(member_configs, "flag"))
        caught.append(found)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        rolled = iter(_rollouts_together([job for jobs, _ in plans for job in jobs]))
    done = []
    for (jobs, finish), found in zip(plans, caught, strict=True):
        with warnings.catch_warnings(record=True) as more:
            warnings.simplefilter("always")
            reported = []
            for pipe, start, kwargs in jobs:
                forecast, raised = next(rolled)
                known, share = kwargs["known"], kwargs["share"]
                reported.append(_reported(forecast, raised, pipe, start, known, share))
            forecasts = finish(reported)
        done.append((forecasts, [(w.category, str(w.message)) for w in [*found, *more]]))
    return done


#: The share of novel states in a member's warning that a forecast left the training data
#: (:func:`~skgranular.forecasting.extrapolation.extrapolation_messages`).
_NOVEL_SHARE = re.compile(r"(left the training data: )(\d+)(% of the stencil states)")


def _grouped_warnings(by_message: dict) -> list[tuple[type, str, list[int]]]:
    """The members' warnings, each message once with the members that raised it; the
    members' warnings that a forecast left the training data, which differ only in their
    share of novel states, as one message with the range of their shares."""
    groups: dict = {}
    for (category, message), ids in by_message.items():
        match = _NOVEL_SHARE.search(message)
        key = (category, _NOVEL_SHARE.sub(r"\1{}\3", message) if match else message)
        share = int(match.group(2)) if match else None
        entry = groups.setdefault(key, ([], []))
        entry[0].extend(ids)
        if share is not None:
            entry[1].append(share)
    out = []
    for (category, message), (ids, shares) in groups.items():
        if shares:
            lo, hi = min(shares), max(shares)
            message = message.replace("{}", f"{lo}" if lo == hi else f"{lo}-{hi}", 1)
        out.append((category, message, sorted(ids)))
    return out


def _nominal_column(traj) -> tuple | None:
    """The column a run was made of, when its settings say (the DEM loaders record the
    material and the nominal aspect ratio of every replica), else None."""
    dem = traj.settings.get("dem")
    if isinstance(dem, Mapping) and dem.get("aspect_ratio_nominal") is not None:
        return dem.get("material"), float(dem["aspect_ratio_nominal"])
    return None


def _check_distinct(trajs) -> None:
    """Refuse replicas of one column for a conformal calibration: training columns of one
    scaled width (to a millionth), or runs their settings name as runs of one column
    (the DEM benchmark's ``column.replicas``, each scaled through its own measured h0, so
    that their widths differ by its scatter).  Each would count as a calibration column
    of its own (calibrating levels their distinct columns cannot), and one left out while
    its twin is learned from would score the replicas' scatter as the model's error."""
    widths = np.array([float(t.column_width) for t in trajs])
    nominal = [_nominal_column(t) for t in trajs]
    for k, w in enumerate(widths):
        twins = np.flatnonzero(np.isclose(widths, w, rtol=1e-6, atol=0.0))
        what = f"share the scaled width L = {w:.6g}"
        if twins.size < 2 and nominal[k] is not None:
            twins = np.flatnonzero([n == nominal[k] for n in nominal])
            what = f"are runs of one column, {nominal[k][0]} A = {nominal[k][1]:g}"
        if twins.size > 1:
            raise ValueError(
                f"interval='conformal' needs distinct training columns: columns "
                f"{twins.tolist()} {what} (replicas of one column, or one configuration "
                "given twice); give each column once (the mean of its replicas, say: "
                "load_dem_benchmark returns it)."
            )


class CollapseEnsemble(BaseEstimator):
    """Forecasters fitted on independent random centres; their spread is the
    uncertainty of a forecast.

    ``fit`` solves the training configurations once and fits ``n_members`` clones of
    ``forecaster`` on the trajectories, each with integers of its own for every
    nested parameter whose name ends in ``random_state`` (so each draws its own RBF
    centres) and, with ``bootstrap=True``, on its own resample of the
    configurations.  ``predict`` rolls every member out and returns an
    :class:`EnsembleForecast` per configuration; ``score`` is minus the RMSE of eq. 18
    of the members' mean, so :class:`~sklearn.model_selection.GridSearchCV` tunes the
    members' parameters (``forecaster__pipeline__...``) as it is.

    *Row mode*: as for the forecaster, ``fit(X, y)`` with targets fits the members on
    site rows; ``predict`` is then the mean of their one-step predictions and
    ``score`` its R^2 (so scikit-learn's conformance checks exercise the ensemble).

    Parameters
    ----------
    forecaster : CollapseForecaster, default=None
        The template of the members; ``None`` means ``CollapseForecaster(rbf_pipeline())``,
        the paper's pipeline, whose members differ in their 1e4 random centres.  A
        template whose ``pipeline`` is None takes ``CollapseForecaster()``'s default
        pipeline, whose 1000 centres are chosen by farthest-point sampling: its members
        differ only in the first of them, so their spread is small (use
        ``interval="conformal"``).  A template without ``random_state`` parameters
        gives identical members unless ``bootstrap=True``.  The members do not check
        their forecasts against a trajectory's frames: the template's
        ``error_tolerance`` is not passed on (it was set from the template's own folds;
        the band is the ensemble's statement of its error).
    n_members : int, default=10
        Number of members.
    bootstrap : bool, default=False
        Fit each member on a resample, with replacement, of the training
        configurations (of the rows in row mode).
    random_state : int, RandomState instance or None, default=None
        Draws the members' seeds and resamples.
    n_jobs : int or None, default=None
        Members fitted and rolled out in parallel through joblib.
    interval : {"spread", "conformal"}, default="spread"
        What a forecast's bands are.  ``"spread"``: the members' quantiles, the
        variance of the fit (over-confident, docs "Uncertainty").  ``"conformal"``:
        calibrated intervals, from forecasts of the training columns by members that
        did not learn from them (:mod:`skgranular.forecasting.conformal`): with ``F``
        folds, member ``k`` skips the columns ``j`` with ``j mod F = k mod F``, and
        after the fit forecasts them.  Needs at least two training columns, each given
        once (replicas of one column, of equal widths, are refused: pass their mean), a
        member per fold, and no ``bootstrap``; ``n`` columns calibrate levels up to
        ``n / (n + 1)`` (nine for 90 %), beyond which the intervals are unbounded.
    calibration_folds : int, default=3
        ``F`` above, at least 2 (at most the number of training columns: as many as
        columns leaves one column out of each member).  Fewer folds put more members
        on each skipped column, whose forecast then errs more like the whole
        ensemble's, and each member learns from fewer columns; 3 gave sharper and
        better calibrated intervals than one column per fold in the coverage study, and
        2 (with ``pairing="fold"``) sharper runout intervals still, 0.046 wide against
        0.18, closer to their nominal level; with ``pairing="member"`` the folds matter
        less (0.045 against 0.035).
    calibration_partitions : int, default=1
        ``P``: how many partitions of the training columns into ``F`` folds the members
        are spread over, from 1 to ``n_members // F``.  Member ``k`` skips fold
        ``k mod F`` of partition ``(k // F) mod P``; partition 0 puts column ``j`` in fold
        ``j mod F``, the others are drawn at random (with ``random_state``).  With
        ``P > 1`` the members that skip a column learned from different columns, so
        their median errs more like the whole ensemble's than one fold's does (the
        subsampling of the jackknife+-after-bootstrap, Kim, Xu and Barber 2020), and
        ``pairing="fold"`` pairs each column's residual with the median of the members
        that skipped it; ``"fold-pooled"`` needs ``P = 1``.  Over draws of the solver's
        columns it did not sharpen the default's intervals (docs "Uncertainty").
    pairing : {"member", "fold", "fold-pooled", "ensemble"}, default="member"
        What the calibrated interval of a quantity (runout, stop time, wall height) is
        built on, with ``interval="conformal"``.  ``"fold"``: each training column's
        residual is added to the median of the members of its own fold on the new
        column (the pairing of CV+, Barber et al. 2021), so a bias the members of a fold
        share cancels; ``"fold-pooled"``: the same values, scored as the error of the
        estimate pooled over the folds, which the calibration measures by forecasting
        up to ``MAX_PROBES`` probe columns between the training columns with every
        member (:meth:`~skgranular.forecasting.conformal.ConformalCalibration.pooling_factor`);
        ``"member"``: each member's own residual on a column it skipped is added to its
        own value on the new column, and a column's paired value is the median of its
        members' (CV+ with each member a model of its own, so a bias each member carries
        cancels even when the members of a column learned from different columns);
        ``"ensemble"``: to the median of all the members, the interval centred on it
        plus the columns' mean residual.  On 30 held-out columns of the solver, three
        folds, the mean 90 % runout intervals were 0.035 wide with ``"member"``, 0.18
        with ``"fold"`` and 0.68 with ``"ensemble"``, each holding every runout; over
        draws of the training columns ``"member"`` was the sharper of the two on the
        draws the default was chosen on, at the same coverage, and holds 0.99 of the
        runouts at 90 %; ``"fold-pooled"`` is sharper still and holds 0.84-0.94 of
        them, below its level for some of its variants (docs "Uncertainty").  The
        heights' band is the same either way.
    verbose : int, default=0
        Above 0, ``fit`` counts each member fitted (and, with ``interval="conformal"``,
        each member's forecast of its skipped columns), and ``predict`` and ``score``
        each member's rollouts, on standard error, with an estimate of the time left: a
        bar on a terminal, a line per member elsewhere (:mod:`skgranular._progress`,
        scikit-learn's convention).  0 writes nothing; the command line passes 1 only
        when standard error is a terminal.

    Attributes
    ----------
    members_ : list of CollapseForecaster
        The fitted members.  Their ``t_end`` is the ensemble's ``t_end_``, so their
        forecasts share one time grid whatever a resample holds.
    member_seeds_ : list of dict
        ``{parameter name: integer}`` of each member's ``random_state`` parameters,
        all distinct.
    bootstrap_indices_ : list of ndarray or None
        Indices of each member's training configurations (``bootstrap=True``
        outside row mode).
    fit_mode_ : {"configurations", "rows"}
    t_end_ : float or None
        End time of the rollouts (None in row mode).
    held_out_ : list of list of int, or None
        The training columns each member skipped (``interval="conformal"``).
    calibration_ : ConformalCalibration or None
        The scores of the skipped columns (``interval="conformal"``).
    calibration_seconds_ : float or None
        Wall time of the calibration's rollouts and scores.
    training_trajectories_ : list of CollapseTrajectory
        The solved training configurations, shared by the members.
    n_features_in_ : int

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn.preprocessing import StandardScaler
    >>> from skgranular import (CollapseEnsemble, CollapseForecaster,
    ...                         EulerianStencilTransformer, MultiquadricRBFRegressor)
    >>> pipe = make_pipeline(EulerianStencilTransformer(dx=0.04, dt=0.02), StandardScaler(),
    ...     MultiquadricRBFRegressor(epsilon=10, n_centers=300, alpha=1e-3, random_state=0))
    >>> member = CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0)
    >>> ensemble = CollapseEnsemble(member, n_members=3, random_state=0).fit([0.5, 1.5])
    >>> [forecast] = ensemble.predict([1.0])
    >>> forecast.n_members, forecast.mean.shape == forecast.members[0].h.shape
    (3, True)
    >>> lower, upper = forecast.band(0.9)
    >>> bool((lower <= upper).all()), bool(ensemble.score([1.0]) > -0.1)
    (True, True)
    """

    def __init__(
        self,
        forecaster: CollapseForecaster | None = None,
        *,
        n_members: int = 10,
        bootstrap: bool = False,
        random_state: int | np.random.RandomState | None = None,
        n_jobs: int | None = None,
        interval: str = "spread",
        calibration_folds: int = 3,
        calibration_partitions: int = 1,
        pairing: str = "member",
        verbose: int = 0,
    ) -> None:
        self.forecaster = forecaster
        self.n_members = n_members
        self.bootstrap = bootstrap
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.interval = interval
        self.calibration_folds = calibration_folds
        self.calibration_partitions = calibration_partitions
        self.pairing = pairing
        self.verbose = verbose

    def set_params(self, **params) -> CollapseEnsemble:
        """Set parameters; those of the default template (``forecaster__...`` with
        ``forecaster=None``) are set on ``CollapseForecaster(rbf_pipeline())``, made
        explicit.

        Parameters
        ----------
        **params : dict
            Parameters by name, as for any scikit-learn estimator (``step__name`` for
            those of a nested estimator).

        Returns
        -------
        self : CollapseEnsemble
            This estimator.
        """
        explicit_defaults(self, params, {"forecaster": lambda: CollapseForecaster(rbf_pipeline())})
        return super().set_params(**params)

    def _check_verbose(self) -> None:
        v = self.verbose
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
            raise TypeError(f"verbose must be an integer, got {type(v).__name__} {v!r}.")

    def _template(self) -> CollapseForecaster:
        self._check_verbose()
        n = self.n_members
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"n_members must be a positive integer, got {n!r}.")
        if n > MAX_MEMBERS:
            raise ValueError(
                f"n_members={n!r} would fit {n} forecasters, each a fit of its RBF system "
                f"and a rollout of every configuration forecast: more than {MAX_MEMBERS}; "
                "bands from 20 to 100 members are the documented use."
            )
        check_choice("bootstrap", self.bootstrap, (True, False))
        check_choice("interval", self.interval, ("spread", "conformal"))
        check_choice("pairing", self.pairing, PAIRINGS)
        if self.interval == "conformal" and self.bootstrap:
            raise ValueError(
                "interval='conformal' leaves one training column out of each member; "
                "bootstrap=True resamples them otherwise: give one of the two."
            )
        if self.forecaster is None:
            return CollapseForecaster(rbf_pipeline())
        template = self.forecaster
        if not isinstance(template, CollapseForecaster):
            hint = {
                "TwoGridForecaster": " (of a two-grid model, pass the part that forecasts "
                "the column: its wide_ or narrow_)",
                "AveragedForecaster": " (of an average, pass a member, members_[0]: the "
                "ensemble's members draw centres of their own)",
            }.get(type(template).__name__, "")
            raise TypeError(
                f"forecaster must be a CollapseForecaster, got {type(template).__name__}{hint}."
            )
        if template.pipeline is None:  # its random_state parameters, for the members' seeds
            template = clone(template).set_params(pipeline=default_pipeline())
        if template.error_tolerance is not None:
            # the template's tolerance was set from its own folds' forecasts; a member
            # skips columns and draws centres of its own, and the ensemble's band, not a
            # member's error, is what it reports
            template = clone(template).set_params(error_tolerance=None)
        return template

    def _draw_seeds(self, template):
        """Distinct seeds of every member's ``random_state`` parameters, and a seed of
        each member's resample (None without bootstrap), all from ``random_state``."""
        rng = check_random_state(self.random_state)
        seeds = member_seeds(template, self.n_members, rng)
        resamples = [None] * self.n_members
        if self.bootstrap:
            resamples = [int(r) for r in rng.randint(_SEED_MAX, size=self.n_members)]
        return seeds, resamples

    def _skipped_columns(self, n: int, folds: int) -> list[list[int]]:
        """The training columns each member skips: member ``k`` is in fold ``k mod F`` of
        partition ``(k // F) mod P``; partition 0 puts column ``j`` in fold ``j mod F``,
        the others are random partitions (with ``random_state``) into folds of sizes
        differing by one at most."""
        partitions = self.calibration_partitions
        if (
            isinstance(partitions, bool)
            or not isinstance(partitions, numbers.Integral)
            or not 1 <= partitions <= max(1, self.n_members // folds)
        ):
            raise ValueError(
                f"calibration_partitions must be an integer from 1 to n_members // "
                f"calibration_folds = {self.n_members} // {folds} (a member per fold of "
                f"each partition), got {partitions!r}."
            )
        if partitions > 1 and self.pairing == "fold-pooled":
            raise ValueError(
                "pairing='fold-pooled' scores each column against its fold-mates, which "
                f"calibration_partitions={partitions} leaves without one fold of their "
                "own: use calibration_partitions=1, or pairing='fold' or 'ensemble'."
            )
        fold_of = [np.arange(n) % folds]
        if partitions > 1:  # drawn only here: one partition leaves random_state untouched
            rng = check_random_state(self.random_state)
            for _ in range(1, int(partitions)):
                fold_of.append(fold_of[0][rng.permutation(n)])
        return [
            np.flatnonzero(fold_of[(k // folds) % partitions] == k % folds).tolist()
            for k in range(self.n_members)
        ]

    def fit(self, X, y=None) -> CollapseEnsemble:
        """Fit the members.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            Configurations to learn from (aspect ratios are solved once, with the
            template's ``solver_dx`` and ``memory``); with ``y``, site rows.
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows (row mode).

        Returns
        -------
        self : CollapseEnsemble
            The fitted estimator.
        """
        template = self._template()
        self.held_out_, self.calibration_, self.calibration_seconds_ = None, None, None
        if y is not None:
            if self.interval == "conformal":
                raise ValueError(
                    "interval='conformal' calibrates on whole columns: fit on "
                    "configurations (aspect ratios or trajectories), not site rows."
                )
            # checked before any resample, which could leave a bad row out of every member
            _refuse_configurations(X, fitting=True)
            X, y = check_X_y(X, y, multi_output=True, y_numeric=True)
            seeds, resamples = self._draw_seeds(template)
            data = [(X, y) if r is None else resample(X, y, random_state=r) for r in resamples]
            samples = None
            self.fit_mode_, self.t_end_, self.training_trajectories_ = "rows", None, []
            members = [clone(template).set_params(**s) for s in seeds]
        else:
            pipe = template.pipeline
            framework = framework_of(pipe)
            trajs = solve_configurations(
                check_configurations(X),
                dx=min(float(template.solver_dx), float(framework.dx)),
                output_interval=float(framework.dt),
                memory=template.memory,
                n_jobs=self.n_jobs,
            )
            seeds, resamples = self._draw_seeds(template)
            n = len(trajs)  # the indices resample() would draw
            samples = [
                None if r is None else check_random_state(r).randint(n, size=n) for r in resamples
            ]
            if self.interval == "conformal":
                folds = self.calibration_folds
                _check_distinct(trajs)
                if isinstance(folds, numbers.Integral) and not isinstance(folds, bool):
                    folds = min(int(folds), n)
                if n < 2 or not isinstance(folds, int) or folds < 2 or self.n_members < folds:
                    raise ValueError(
                        f"interval='conformal' leaves a fold of the training columns out of "
                        f"each member and needs at least two columns, from 2 to that many "
                        f"folds and a member per fold: got {n} column(s), "
                        f"calibration_folds={self.calibration_folds!r} and "
                        f"n_members={self.n_members}."
                    )
                self.held_out_ = self._skipped_columns(n, folds)
                samples = [[i for i in range(n) if i not in out] for out in self.held_out_]
            t_end = template.t_end  # None: as the forecaster reckons it, from all of them
            if t_end is None:
                t_end = max(t.t_rest if t.t_rest is not None else t.t[-1] for t in trajs)
            self.fit_mode_, self.t_end_, self.training_trajectories_ = (
                "configurations",
                float(t_end),
                trajs,
            )
            data = [(trajs if s is None else [trajs[i] for i in s], None) for s in samples]
            members = [clone(template).set_params(t_end=self.t_end_, **s) for s in seeds]
        steps = self.n_members * (
            1 if self.held_out_ is None else 3 if self.pairing == "fold-pooled" else 2
        )
        with Progress(steps, "ensemble", verbose=self.verbose, unit="member") as progress:
            self.members_ = []
            # a generator: each member is counted as it comes back from its worker
            fitted = Parallel(n_jobs=self.n_jobs, return_as="generator")(
                delayed(m.fit)(Xm, ym) for m, (Xm, ym) in zip(members, data, strict=True)
            )
            for k, member in enumerate(fitted):
                self.members_.append(member)
                progress.update(what=f"member {k} fitted")
            if y is None:  # members fitted in worker processes come back with copies
                for member, (subset, _) in zip(self.members_, data, strict=True):
                    member.training_trajectories_ = subset
            self.member_seeds_ = seeds
            self.bootstrap_indices_ = samples if self.bootstrap else None
            if self.held_out_ is not None:
                start = time.perf_counter()
                self.calibration_ = self._calibrate(progress)
                self.calibration_seconds_ = time.perf_counter() - start
        self.n_features_in_ = self.members_[0].n_features_in_
        _copy_feature_names(self, self.members_[0])
        return self

    def _calibrate(self, progress: Progress) -> ConformalCalibration:
        """Each member forecasts the column it skipped (counted on ``progress``); the
        scores of every column against itself.  The skipped columns at the ends of the
        range are extrapolations of their members, whose warnings are expected and not
        raised."""
        trajs = self.training_trajectories_
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            warnings.simplefilter("ignore", RolloutWarning)
            skipped = [[trajs[j] for j in out] for out in self.held_out_]
            done = []
            for k, forecasts in enumerate(
                _calibration_forecasts(self.members_, skipped, self.n_jobs)
            ):
                done.append(forecasts)
                progress.update(what=f"member {k} forecast its skipped columns")
        errors, failed, n, column_members = [], [], len(trajs), []
        residuals = {name: [] for name in CALIBRATED_QUANTITIES}
        member_residuals = {name: [] for name in CALIBRATED_QUANTITIES}
        estimates = {name: [] for name in CALIBRATED_QUANTITIES}
        spreads = {name: [] for name in CALIBRATED_QUANTITIES}
        widths = np.array([t.column_width for t in trajs])
        interior = []
        for j, truth in enumerate(trajs):
            # interior: inside the widths every member that skipped it learned from
            learned = [
                np.delete(widths, out) for out in self.held_out_ if j in out and len(out) < n
            ]
            interior.append(bool(learned) and all(w.min() < widths[j] < w.max() for w in learned))
            runs = [
                f[out.index(j)]
                for (f, _), out in zip(done, self.held_out_, strict=True)
                if j in out
            ]
            ok = [f for f in runs if f.rollout_status.ok]
            failed.append(len(runs) - len(ok))
            column_members.append(tuple(k for k, out in enumerate(self.held_out_) if j in out))
            truths, values = {}, {}  # per quantity: the column's, each member's (NaN: none)
            for name, func in CALIBRATED_QUANTITIES.items():
                truths[name] = func(truth)
                own = [func(f) if f.rollout_status.ok else None for f in runs]
                values[name] = np.array([np.nan if v is None else float(v) for v in own])
                member_residuals[name].append(
                    np.full(len(runs), np.nan)
                    if truths[name] is None
                    else float(truths[name]) - values[name]
                )
            if not ok:
                errors.append(np.array([np.inf]))
                for name in residuals:
                    residuals[name].append(np.nan)
                    estimates[name].append(np.nan)
                    spreads[name].append(np.nan)
                continue
            forecast = EnsembleForecast(ok)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ShortReferenceWarning)
                h = reference_on(ok[0], truth)
            wet = (h > WET_HEIGHT) | (forecast.mean > WET_HEIGHT)
            wet[0] = False
            errors.append(np.abs(h - forecast.mean)[wet])
            succeeded = np.array([f.rollout_status.ok for f in runs])
            for name, value in truths.items():
                members = values[name][succeeded]  # as forecast.quantity() reads them
                median = float(np.nanmedian(members)) if np.isfinite(members).any() else np.nan
                residuals[name].append(np.nan if value is None else float(value) - median)
                estimates[name].append(median)
                spreads[name].append(spread_of(members))
        n_folds = len({tuple(out) for out in self.held_out_})
        groups, column_folds = None, np.arange(n) % n_folds
        if self.calibration_partitions != 1:  # a group per column: the members that skipped it
            groups, column_folds = tuple(column_members), np.arange(n)
        probes = None
        if self.pairing == "fold-pooled":
            probes = self._probe_fold_estimates(n_folds, progress)
        return ConformalCalibration(
            errors,
            {name: np.array(r) for name, r in residuals.items()},
            widths,
            failed,
            estimates={name: np.array(v) for name, v in estimates.items()},
            spreads={name: np.array(v) for name, v in spreads.items()},
            interior=np.array(interior),
            column_folds=column_folds,
            pairing=self.pairing,
            probe_fold_estimates=probes,
            quantity_definitions="interpolated",
            group_members=groups,
            column_members=tuple(column_members),
            member_residuals=member_residuals,
        )

    def _probes(self) -> list[float]:
        """Aspect ratios between the training columns that no member learned from, at
        most ``MAX_PROBES`` (every ``k``-th geometric midpoint of neighbouring columns);
        none unless every training column knows its aspect ratio and a member's model
        puts an aspect ratio where that column lies (so that a probe is a column of the
        training data's kind)."""
        trajs = self.training_trajectories_
        ratios = [t.aspect_ratio for t in trajs]
        if any(a is None for a in ratios):
            return []
        member = self.members_[0]
        for t in trajs:
            width = model_width(member, float(t.aspect_ratio))
            if not math.isclose(width, t.column_width, rel_tol=1e-6):
                return []
        a = np.unique(np.asarray(ratios, dtype=float))
        mids = np.sqrt(a[1:] * a[:-1])
        if mids.size > MAX_PROBES:
            mids = mids[np.round(np.linspace(0, mids.size - 1, MAX_PROBES)).astype(int)]
        return [float(m) for m in mids]

    def _probe_fold_estimates(self, n_folds: int, progress: Progress) -> dict | None:
        """Per calibrated quantity, each fold's median on each probe (``_probes``), of
        shape (n_probes, n_folds), NaN where a fold's members all failed; None without
        probes.  The probes' forecasts are counted on ``progress``."""
        probes = self._probes()
        if not probes:
            # the steps counted for the probes' forecasts, done at once
            progress.update(len(self.members_), what="no probe columns")
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            warnings.simplefilter("ignore", RolloutWarning)
            runs = []
            configs = [probes] * len(self.members_)
            for k, (forecasts, _) in enumerate(
                _calibration_forecasts(self.members_, configs, self.n_jobs)
            ):
                runs.append(forecasts)
                progress.update(what=f"member {k} forecast the probes")
        out = {}
        for name, func in CALIBRATED_QUANTITIES.items():
            values = np.full((len(probes), len(runs)), np.nan)
            for k, forecasts in enumerate(runs):
                for p, f in enumerate(forecasts):
                    if f.rollout_status.ok:
                        value = func(f)
                        values[p, k] = np.nan if value is None else float(value)
            table = np.full((len(probes), n_folds), np.nan)
            for fold in range(n_folds):
                mine = values[:, [k % n_folds == fold for k in range(len(runs))]]
                has = np.isfinite(mine).any(axis=1)
                table[has, fold] = np.nanmedian(mine[has], axis=1)
            out[name] = table
        return out

    def _refusal(self, config, member: CollapseForecaster, n_failed: int = 0) -> str | None:
        """Why the training columns cannot vouch for a band of ``config``, or None: it
        lies outside their range, or more than half the members failed on it, or all
        but one (the survivors agree more than the ensemble would, so their band would
        narrow; one survivor's spread is none)."""
        widths = np.array([t.column_width for t in self.training_trajectories_])
        known = TrainingRange(widths, np.zeros((1, 1)), 0.0)
        problem = known.configuration_problem(model_width(member, config))
        label = configuration_label(config)
        if problem is not None:
            return f"{label}: {problem}"
        n = len(self.members_)
        why = failure_refusal(n_failed, n)
        if why is not None:
            return (
                f"{label}: {why}, and the band of the {n - n_failed} left would be narrower "
                "than the ensemble's, not surer"
            )
        return None

    def _forecasts(self, configs: list) -> list:
        """Per configuration, an EnsembleForecast, or when every member failed the
        first member's flagged forecast; each failed member warned about."""
        self._check_verbose()
        done = []
        with Progress(
            len(self.members_), "ensemble predict", verbose=self.verbose, unit="member"
        ) as progress:
            # in joblib's workers each member is counted as its rollouts come back; in
            # this process the members roll out together and are counted at the end
            for k, result in enumerate(
                _members_forecasts(self.members_, [configs] * len(self.members_), self.n_jobs)
            ):
                done.append(result)
                progress.update(what=f"member {k} rolled out {len(configs)} configuration(s)")
        by_message = {}  # the members' failures are reported below, by member
        for m, (_, caught) in enumerate(done):
            for category, message in caught:
                if not issubclass(category, RolloutWarning):
                    by_message.setdefault((category, message), []).append(m)
        for category, message, ids in _grouped_warnings(by_message):
            who = "member" if len(ids) == 1 else "members"
            warn(
                f"ensemble {who} {', '.join(map(str, ids))} ({len(ids)} of {len(done)}): {message}",
                category,
            )
        out = []
        for k, config in enumerate(configs):
            runs = [forecasts[k] for forecasts, _ in done]
            status = [f.rollout_status for f in runs]
            ok = [(m, f) for m, f in enumerate(runs) if status[m].ok]
            failed = {m: s.cause for m, s in enumerate(status) if not s.ok}
            for m, cause in failed.items():
                warn(
                    f"ensemble member {m} failed on configuration {k} "
                    f"({configuration_label(config)}) at step "
                    f"{status[m].failed_step}: {cause}; it is left "
                    f"out of that forecast ({len(ok)} of {len(runs)} members remain).",
                    RolloutWarning,
                )
            if ok:
                label = configuration_label(config)
                # "A=3" must not take the messages of "A=3 (0.3 m high)", a physical column
                of_label = re.compile(rf"\bof {re.escape(label)} (?!\()")
                warned = {}
                for (_, message), ids in by_message.items():
                    if of_label.search(message):
                        for m in ids:
                            warned.setdefault(m, []).append(message)
                out.append(
                    EnsembleForecast(
                        [f for _, f in ok],
                        [m for m, _ in ok],
                        failed,
                        calibration=self.calibration_,
                        refusal=self._refusal(config, self.members_[ok[0][0]], len(failed)),
                        warned=warned,
                    )
                )
            else:
                out.append(runs[0])
        return out

    def predict(self, X) -> list[EnsembleForecast] | np.ndarray:
        """Roll every member out for each configuration.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            The configurations to forecast; in row mode, site rows.

        Returns
        -------
        list of EnsembleForecast, or ndarray of shape (n_rows, 2) in row mode
            A member whose rollout failed is left out, with a :class:`RolloutWarning`
            naming the member and the cause, and listed in the forecast's ``failed``.

        Raises
        ------
        RolloutError
            When every member failed on a configuration.
        """
        check_is_fitted(self, "members_")
        if self.fit_mode_ == "rows":
            return np.mean([m.predict(X) for m in self.members_], axis=0)
        configs = check_configurations(X)
        forecasts = self._forecasts(configs)
        for k, f in enumerate(forecasts):
            if isinstance(f, CollapseTrajectory):
                raise RolloutError(
                    f"every member of the ensemble failed on configuration {k} "
                    f"({configuration_label(configs[k])}), the first with: "
                    f"{f.rollout_status.cause}."
                )
        return forecasts

    def _references(self, configs: list) -> list[CollapseTrajectory]:
        first = self.members_[0]
        framework = framework_of(first.pipeline_)
        return solve_configurations(
            configs,
            dx=min(float(first.solver_dx), float(framework.dx)),
            output_interval=float(framework.dt),
            memory=first.memory,
            n_jobs=self.n_jobs,
        )

    def forecast_with_reference(self, X) -> tuple[list, list]:
        """:meth:`predict`, and the given trajectories or the bundled solver's
        solutions of the aspect ratios (at the members' ``solver_dx``, outputs every
        ``dt``) to compare with: ``(forecasts, references)``.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.

        Returns
        -------
        forecasts : list of EnsembleForecast
        references : list of CollapseTrajectory
        """
        check_is_fitted(self, "members_")
        configs = check_configurations(X)
        return self.predict(configs), self._references(configs)

    def score(self, X, y=None) -> float:
        """Minus the RMSE/h0 of eq. 18 of the members' mean, averaged over X.

        :func:`skgranular.metrics.rollout_rmse` of
        :meth:`EnsembleForecast.mean_trajectory` against the solver (or the
        trajectory given), through :func:`skgranular.metrics.score_forecasts` as
        :meth:`CollapseForecaster.score <skgranular.CollapseForecaster.score>` does:
        a configuration on which every member failed is charged
        ``FAILED_ROLLOUT_ERROR``, so scores stay finite.  In row mode, the R^2 of the
        mean one-step prediction.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            The configurations to score; in row mode, site rows.
        y : array-like, default=None
            Targets of site rows (row mode).

        Returns
        -------
        float
        """
        check_is_fitted(self, "members_")
        if self.fit_mode_ == "rows":
            return row_score(self.predict, X, y)
        configs = check_configurations(X)
        forecasts = [
            f.mean_trajectory() if isinstance(f, EnsembleForecast) else f
            for f in self._forecasts(configs)
        ]
        return score_forecasts(rollout_rmse, forecasts, self._references(configs))
