"""AveragedForecaster: the mean forecast of forecasters that differ in their centres.

A learned map's rollout is sensitive to the draw of its RBF centres: on the DEM
benchmark, models of one configuration that differ in their ``random_state`` alone put
the runout of one held-out column anywhere from 35 % short to 29 % long (:doc:`/dem`).
:class:`AveragedForecaster` fits several clones of one forecaster, each with centres of
its own, and forecasts the pointwise mean of their rollouts (on one grid, so the mean
keeps the mass every member keeps).  Its members are
:class:`~skgranular.CollapseForecaster` or
:class:`~skgranular.forecasting.regimes.TwoGridForecaster` objects;
:func:`~skgranular.fit_recipe` builds one when its folds say the mean forecasts the
left-out columns better than its members do on average.

Unlike :class:`~skgranular.CollapseEnsemble`, which returns the members' spread as a
band, an averaged forecaster returns one :class:`~skgranular.CollapseTrajectory` per
configuration, as a single forecaster does.

Examples
--------
>>> from skgranular import CollapseForecaster
>>> from skgranular.forecasting.averaging import AveragedForecaster
>>> from skgranular.forecasting.forecaster import rbf_pipeline
>>> member = CollapseForecaster(rbf_pipeline("conservative", dx=0.04, dt=0.02,
...                                          n_centers=300, epsilon=3.0),
...                             extrapolation_share=0.25)  # 3 columns: many states are new
>>> model = AveragedForecaster(member, n_members=3, random_state=0).fit([0.5, 1.0, 2.0])
>>> [forecast] = model.predict([1.5])
>>> forecast.settings["n_members"], bool(abs(forecast.mass()[-1] / forecast.mass()[0] - 1) < 1e-12)
(3, True)
"""

from __future__ import annotations

import numbers
import re
import warnings

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError

from skgranular._validation import check_choice, check_seed
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import DataMismatchWarning, RolloutError, RolloutWarning, warn
from skgranular.forecasting.configurations import check_configurations, configuration_label
from skgranular.forecasting.ensemble import _member_forecasts, member_seeds
from skgranular.forecasting.ensemble_forecast import EnsembleForecast
from skgranular.forecasting.extrapolation import NOVELTY_KEY, forecast_error_message
from skgranular.forecasting.forecaster import (
    CollapseForecaster,
    _copy_feature_names,
    default_pipeline,
    explicit_defaults,
    row_score,
)
from skgranular.forecasting.regimes import TwoGridForecaster
from skgranular.metrics import rollout_rmse, score_forecasts

__all__ = ["MAX_AVERAGED", "AveragedForecaster", "fit_alike", "mean_forecast", "merged_warnings"]

#: The most members an averaged forecaster fits (each a fit and a rollout per forecast).
MAX_AVERAGED = 100


def mean_forecast(forecasts: list[CollapseTrajectory]) -> CollapseTrajectory:
    """The pointwise mean of forecasts on one grid, which record how many were averaged.

    The heights' mean keeps the mass each forecast keeps; the velocity is the mean of
    the members' velocities (:meth:`EnsembleForecast.mean_trajectory
    <skgranular.EnsembleForecast.mean_trajectory>`).  The mean records
    ``settings["n_members"]`` and, where the members record one, the largest share of
    novel stencil states among them (``"novel_share"``).

    Parameters
    ----------
    forecasts : list of CollapseTrajectory
        At least one, all on one grid of ``x`` and ``t``.

    Returns
    -------
    CollapseTrajectory
        On the forecasts' grid; it keeps the settings every forecast records alike.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory
    >>> from skgranular.forecasting.averaging import mean_forecast
    >>> x = np.array([0.25, 0.75])
    >>> runs = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
    ...                            u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
    >>> mean_forecast(runs).h[1].tolist()
    [0.5, 0.2]
    """
    mean = EnsembleForecast(list(forecasts)).mean_trajectory()
    first = forecasts[0]
    for key, value in first.settings.items():  # what every member records alike
        if key not in mean.settings and all(_same(f.settings.get(key), value) for f in forecasts):
            mean.settings[key] = value
    shares = [f.settings.get(NOVELTY_KEY) for f in forecasts]
    shares = [float(s) for s in shares if isinstance(s, numbers.Real)]
    if shares:
        mean.settings[NOVELTY_KEY] = max(shares)
    mean.settings["source"] = "AveragedForecaster"
    return mean


def _same(a, b) -> bool:
    """Whether two settings' values are the same (numbers, strings, arrays, None)."""
    if type(a) is not type(b):
        return False
    try:
        return bool(np.all(np.asarray(a == b)))
    except (TypeError, ValueError):
        return False


#: A number in a warning: members' warnings that differ in their numbers alone are one.
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def merged_warnings(per_member: list, n_members: int) -> list[tuple[type, str]]:
    """Each member's warnings (a list of ``(category, message)`` per member) merged
    across the members: the n-th warning of a kind (its category and its message with the
    numbers masked) of each member is one warning, the first member's, saying how many
    members raised it when not all did, and that their numbers differ when they do.  A
    member's own warnings of one kind (two parts' fits, say) stay apart."""
    groups: dict = {}
    for m, found in enumerate(per_member):
        seen: dict = {}
        for category, message in found:
            kind = (category, _NUMBER.sub("#", message))
            nth = seen[kind] = seen.get(kind, -1) + 1
            entry = groups.setdefault((*kind, nth), [message, set(), set()])
            entry[1].add(m)
            entry[2].add(message)
    out = []
    for (category, _, _), (message, members, texts) in groups.items():
        if len(texts) > 1:
            message += (
                f" (member {min(members)}'s numbers; {len(members)} of the {n_members} "
                "members warn alike)"
            )
        elif len(members) < n_members:
            message += f" ({len(members)} of the {n_members} members)"
        out.append((category, message))
    return out


def fit_alike(fits: list) -> list:
    """Run ``fits`` (functions of no argument, one per member) and raise their warnings
    merged (:func:`merged_warnings`): eight fits that each warn of their error once, in
    numbers of their own, warn once."""
    results, caught = [], []
    for fit in fits:
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always")
            results.append(fit())
        caught.append([(w.category, str(w.message)) for w in found])
    for category, message in merged_warnings(caught, len(fits)):
        warn(message, category)
    return results


def _on_failure(member, config) -> str:
    """What ``member`` does with a failed rollout of ``config``: its own ``on_failure``,
    or that of the part of a two-grid model that forecasts it."""
    if hasattr(member, "on_failure"):
        return member.on_failure
    if isinstance(member, TwoGridForecaster) and member.fit_mode_ == "configurations":
        [name] = member.models_for([config])
        return getattr(member, f"{name}_").on_failure
    return "raise"


def _with_pipelines(template):
    """``template`` with the default pipeline wherever it has none, so that its members'
    ``random_state`` parameters exist to be drawn."""
    if isinstance(template, CollapseForecaster):
        if template.pipeline is None:
            return clone(template).set_params(pipeline=default_pipeline())
        return template
    parts = {
        name: _with_pipelines(getattr(template, name) or CollapseForecaster())
        for name in ("wide", "narrow")
    }
    return clone(template).set_params(**parts)


class AveragedForecaster(BaseEstimator):
    """Forecast the mean rollout of forecasters that differ in their RBF centres.

    Parameters
    ----------
    forecaster : CollapseForecaster or TwoGridForecaster, default=None
        The template; each member is a clone whose nested ``random_state`` parameters
        get integers of their own.  None: ``CollapseForecaster()``.
    n_members : int, default=8
        How many members are fitted and averaged.
    random_state : int, RandomState instance or None, default=None
        Draws the members' seeds.

    Attributes
    ----------
    members_ : list of CollapseForecaster or TwoGridForecaster
        The fitted members.
    member_seeds_ : list of dict
        Each member's ``random_state`` parameters.
    fit_mode_ : {"configurations", "rows"}
        As :class:`~skgranular.CollapseForecaster`'s.
    n_features_in_ : int
        Features of a site row (those of the first member).
    recipe_ : dict
        Only on a model returned by :func:`~skgranular.fit_recipe`: the choice, its
        validation scores and every candidate (see its Returns).

    See Also
    --------
    skgranular.CollapseEnsemble : the members' spread as a band.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.averaging import AveragedForecaster
    >>> rng = np.random.default_rng(0)
    >>> X, y = rng.normal(size=(60, 4)), rng.normal(size=(60, 2))
    >>> AveragedForecaster(n_members=2).fit(X, y).predict(X).shape   # row mode
    (60, 2)
    """

    def __init__(
        self,
        forecaster: CollapseForecaster | TwoGridForecaster | None = None,
        n_members: int = 8,
        random_state: int | np.random.RandomState | None = None,
    ) -> None:
        self.forecaster = forecaster
        self.n_members = n_members
        self.random_state = random_state

    def set_params(self, **params) -> AveragedForecaster:
        """Set parameters; those of the default template (``forecaster__...`` with
        ``forecaster=None``) are set on ``CollapseForecaster()``, made explicit.

        Parameters
        ----------
        **params : dict
            Parameters by name, as for any scikit-learn estimator (``step__name`` for
            those of a nested estimator).

        Returns
        -------
        self : AveragedForecaster
            This estimator.
        """
        explicit_defaults(self, params, {"forecaster": CollapseForecaster})
        return super().set_params(**params)

    def _template(self):
        n = self.n_members
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n:
            raise ValueError(f"n_members must be a positive integer, got {n!r}.")
        if n > MAX_AVERAGED:
            raise ValueError(
                f"n_members={n!r} would fit and roll out {n} forecasters for every "
                f"forecast: more than {MAX_AVERAGED}."
            )
        template = CollapseForecaster() if self.forecaster is None else self.forecaster
        if not isinstance(template, (CollapseForecaster, TwoGridForecaster)):
            raise TypeError(
                "forecaster must be a CollapseForecaster or a TwoGridForecaster, got "
                f"{type(template).__name__}."
            )
        template = _with_pipelines(template)
        if not any(k.endswith("random_state") for k in template.get_params(deep=True)):
            raise ValueError(
                "forecaster has no random_state parameter for its members to draw: they "
                "would all be the same model; give its pipeline a regressor with one."
            )
        return template

    def fit(self, X, y=None) -> AveragedForecaster:
        """Fit every member on the same data, each with centres of its own.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            Configurations to learn from (aspect ratios are simulated with the bundled
            solver); with ``y`` (row mode), site rows.
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows (row mode).

        Returns
        -------
        self : AveragedForecaster
            The fitted estimator.
        """
        template = self._template()
        seeds = member_seeds(
            template, self.n_members, check_seed("random_state", self.random_state)
        )
        data = X if y is not None else check_configurations(X)
        members = fit_alike(
            [lambda s=s: clone(template).set_params(**s).fit(data, y) for s in seeds]
        )
        return self._with_members(members, seeds, "rows" if y is not None else "configurations")

    def _with_members(self, members, seeds, mode: str) -> AveragedForecaster:
        """Set the fitted attributes from fitted members (``fit``, and
        :func:`~skgranular.fit_recipe`, which fits them on its own prepared data)."""
        self.members_, self.member_seeds_, self.fit_mode_ = list(members), list(seeds), mode
        self.n_features_in_ = self.members_[0].n_features_in_
        _copy_feature_names(self, self.members_[0])
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "members_"):
            raise NotFittedError(
                "This AveragedForecaster instance is not fitted yet. Call 'fit' with "
                "appropriate arguments before using it."
            )

    def models_for(self, X) -> list[str]:
        """Which part of the members forecasts each configuration (``"wide"`` for
        members of one grid; :meth:`TwoGridForecaster.models_for
        <skgranular.forecasting.regimes.TwoGridForecaster.models_for>`).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.

        Returns
        -------
        list of str
        """
        self._check_fitted()
        first = self.members_[0]
        if isinstance(first, TwoGridForecaster):
            return first.models_for(X)
        return ["wide"] * len(check_configurations(X))

    def predict(self, X, *, on_failure: str | None = None) -> list[CollapseTrajectory] | np.ndarray:
        """The mean of the members' forecasts of each configuration.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            In row mode, site rows (the members' mean prediction).
        on_failure : {"raise", "flag"}, optional
            When every member fails on a configuration: raise a
            :class:`~skgranular.exceptions.RolloutError`, or return the first member's
            flagged forecast (with a :class:`~skgranular.exceptions.RolloutWarning`).
            None: the first member's ``on_failure`` (of a two-grid member, that of the
            part that forecasts the configuration).  A member that fails while others do
            not is left out of that mean, with a ``RolloutWarning``.  The members'
            other warnings are raised once each (:func:`merged_warnings`), but for
            their errors against a trajectory's frames: the mean forecast is checked
            once, with the tolerance the members share (of a two-grid member, that of
            the part that forecasts the configuration), and records its own error.

        Returns
        -------
        list of CollapseTrajectory, or ndarray of shape (n_rows, 2) in row mode
            The mean forecasts, which record ``settings["n_members"]`` (those averaged).
        """
        self._check_fitted()
        if self.fit_mode_ == "rows":
            return np.mean([m.predict(X) for m in self.members_], axis=0)
        if on_failure is not None:
            check_choice("on_failure", on_failure, ("raise", "flag"))
        n = len(self.members_)
        out = []
        for k, config in enumerate(check_configurations(X)):
            # one configuration at a time: each warning is then of that configuration
            done = [_member_forecasts(m, [config]) for m in self.members_]
            # a member's failure is told below; its error against the data is the mean's
            told = (RolloutWarning, DataMismatchWarning)
            caught = [[(c, w) for c, w in found if not issubclass(c, told)]
                      for _, found in done]  # fmt: skip
            for category, message in merged_warnings(caught, n):
                warn(message, category)
            runs = [forecasts[0] for forecasts, _ in done]
            ok = [f for f in runs if f.rollout_status.ok]
            label = configuration_label(config)
            if not ok:
                cause = runs[0].rollout_status.cause
                if (on_failure or _on_failure(self.members_[0], config)) == "raise":
                    raise RolloutError(
                        f"every member of the averaged forecaster failed on configuration "
                        f"{k} ({label}), the first with: {cause}."
                    )
                warn(
                    f"every member of the averaged forecaster failed on configuration {k} "
                    f"({label}), the first with: {cause}; the forecast is the first "
                    "member's, flagged.",
                    RolloutWarning,
                )
                runs[0].settings["n_members"] = 0
                out.append(runs[0])
                continue
            if len(ok) < n:
                first = next(f for f in runs if not f.rollout_status.ok)
                warn(
                    f"{n - len(ok)} of the {n} members failed on configuration {k} "
                    f"({label}), the first with: {first.rollout_status.cause}; the "
                    "forecast is "
                    + ("the other's." if len(ok) == 1 else f"the mean of the {len(ok)} others."),
                    RolloutWarning,
                )
            mean = mean_forecast(ok)
            tolerance = getattr(self._part_for(config), "error_tolerance", None)
            if tolerance is not None:
                message = forecast_error_message(mean, config, tolerance, label)
                if message is not None:
                    warn(message, DataMismatchWarning)
            out.append(mean)
        return out

    def _part_for(self, config) -> CollapseForecaster:
        """The first member's forecaster of a configuration (of a two-grid member, the
        part that forecasts it), whose checks the members share."""
        first = self.members_[0]
        if isinstance(first, TwoGridForecaster):
            return getattr(first, f"{first.models_for([config])[0]}_")
        return first

    def forecast_with_reference(self, X, *, on_failure: str | None = None) -> tuple[list, list]:
        """The mean forecasts of configurations and the trajectories to compare them with
        (as :meth:`CollapseForecaster.forecast_with_reference
        <skgranular.CollapseForecaster.forecast_with_reference>`; the scorers of
        :mod:`skgranular.metrics` call it).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.
        on_failure : {"raise", "flag"}, optional
            As in :meth:`predict`.

        Returns
        -------
        forecasts, references : list of CollapseTrajectory
        """
        self._check_fitted()
        configs = check_configurations(X)
        forecasts = self.predict(configs, on_failure=on_failure)
        first = self.members_[0]
        if isinstance(first, TwoGridForecaster):
            return forecasts, first._references(configs)
        return forecasts, first._references(configs, first.pipeline_)

    def score(self, X, y=None) -> float:
        """Minus the mean RMSE over h0 of eq. 18 of the mean forecasts, as
        :meth:`CollapseForecaster.score <skgranular.CollapseForecaster.score>` gives it
        (the R^2 of the mean prediction in row mode).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            The configurations to score; in row mode, site rows.
        y : array-like, default=None
            Targets of site rows (row mode); unused for configurations.

        Returns
        -------
        float
        """
        self._check_fitted()
        if self.fit_mode_ == "rows":
            return row_score(self.predict, X, y)
        return score_forecasts(rollout_rmse, *self.forecast_with_reference(X, on_failure="flag"))
