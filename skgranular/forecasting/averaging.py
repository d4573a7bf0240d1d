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
from sklearn.utils import check_random_state

from skgranular._validation import check_choice
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import RolloutError, RolloutWarning
from skgranular.forecasting.configurations import check_configurations, configuration_label
from skgranular.forecasting.ensemble import _grouped_warnings, _member_forecasts
from skgranular.forecasting.ensemble_forecast import EnsembleForecast
from skgranular.forecasting.extrapolation import NOVELTY_KEY
from skgranular.forecasting.forecaster import CollapseForecaster
from skgranular.forecasting.regimes import TwoGridForecaster
from skgranular.metrics import rollout_rmse, score_forecasts

__all__ = ["MAX_AVERAGED", "AveragedForecaster", "mean_forecast", "warn_alike"]

#: The most members an averaged forecaster fits (each a fit and a rollout per forecast).
MAX_AVERAGED = 100
_SEED_MAX = np.iinfo(np.int32).max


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
    shares = [f.settings.get(NOVELTY_KEY) for f in forecasts]
    shares = [float(s) for s in shares if isinstance(s, numbers.Real)]
    if shares:
        mean.settings[NOVELTY_KEY] = max(shares)
    mean.settings["source"] = "AveragedForecaster"
    return mean


#: A number in a warning: members' warnings that differ in their numbers alone are one.
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _alike(grouped: list, n_members: int) -> list[tuple[type, str]]:
    """The members' warnings (:func:`~skgranular.forecasting.ensemble._grouped_warnings`),
    those that differ in their numbers alone as one: the first member's, saying how many
    members raised it when they are not all alike."""
    groups: dict = {}
    for category, message, ids in grouped:
        key = (category, _NUMBER.sub("#", message))
        entry = groups.setdefault(key, [message, set(), 0])
        entry[1].update(ids)
        entry[2] += 1
    out = []
    for (category, _), (message, ids, variants) in groups.items():
        if variants > 1:
            message += (
                f" (member {min(ids)}'s numbers; {len(ids)} of the {n_members} members warn alike)"
            )
        out.append((category, message))
    return out


def warn_alike(caught: list, n_members: int, stacklevel: int = 3) -> None:
    """Raise the warnings recorded while fitting ``n_members`` members, each kind once:
    those that differ in their numbers alone (a fit's error, say) as the first of them,
    saying how many were alike."""
    groups: dict = {}
    for w in caught:
        key = (w.category, _NUMBER.sub("#", str(w.message)))
        entry = groups.setdefault(key, [str(w.message), 0])
        entry[1] += 1
    for (category, _), (message, count) in groups.items():
        if count > 1:
            message += f" ({count} warnings alike from the {n_members} members' fits; the first's)"
        warnings.warn(message, category, stacklevel=stacklevel)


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
        random_state=None,
    ) -> None:
        self.forecaster = forecaster
        self.n_members = n_members
        self.random_state = random_state

    def _template(self):
        n = self.n_members
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n:
            raise ValueError(f"n_members must be a positive integer, got {n!r}.")
        if n > MAX_AVERAGED:
            raise ValueError(
                f"n_members={n!r} would fit and roll out {n} forecasters for every "
                f"forecast: more than {MAX_AVERAGED}."
            )
        if self.forecaster is None:
            return CollapseForecaster()
        if not isinstance(self.forecaster, (CollapseForecaster, TwoGridForecaster)):
            raise TypeError(
                "forecaster must be a CollapseForecaster or a TwoGridForecaster, got "
                f"{type(self.forecaster).__name__}."
            )
        return self.forecaster

    def _seeds(self, template) -> list[dict]:
        rng = check_random_state(self.random_state)
        names = sorted(k for k in template.get_params(deep=True) if k.endswith("random_state"))
        seeds = rng.randint(_SEED_MAX, size=(int(self.n_members), len(names)))
        return [dict(zip(names, map(int, row), strict=True)) for row in seeds]

    def fit(self, X, y=None) -> AveragedForecaster:
        """Fit every member on the same data, each with centres of its own.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows (row mode).

        Returns
        -------
        self : AveragedForecaster
        """
        template = self._template()
        seeds = self._seeds(template)
        data = X if y is not None else check_configurations(X)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            members = [clone(template).set_params(**s).fit(data, y) for s in seeds]
        warn_alike(caught, len(seeds))
        return self._with_members(members, seeds, "rows" if y is not None else "configurations")

    def _with_members(self, members, seeds, mode: str) -> AveragedForecaster:
        """Set the fitted attributes from fitted members (``fit``, and
        :func:`~skgranular.fit_recipe`, which fits them on its own prepared data)."""
        self.members_, self.member_seeds_, self.fit_mode_ = list(members), list(seeds), mode
        self.n_features_in_ = self.members_[0].n_features_in_
        if hasattr(self.members_[0], "feature_names_in_"):
            self.feature_names_in_ = self.members_[0].feature_names_in_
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

        Returns
        -------
        list of str
        """
        self._check_fitted()
        first = self.members_[0]
        if isinstance(first, TwoGridForecaster):
            return first.models_for(X)
        return ["wide"] * len(check_configurations(X))

    def predict(self, X, *, on_failure: str | None = None):
        """The mean of the members' forecasts of each configuration.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            In row mode, site rows (the members' mean prediction).
        on_failure : {"raise", "flag"}, optional
            When every member fails on a configuration: raise a
            :class:`~skgranular.exceptions.RolloutError`, or return the first member's
            flagged forecast.  None: the first member's ``on_failure`` ("raise" for
            members without one).  A member that fails while others do not is left out
            of that mean, with a :class:`~skgranular.exceptions.RolloutWarning`.

        Returns
        -------
        list of CollapseTrajectory, or ndarray of shape (n_rows, 2) in row mode
            The mean forecasts, which record ``settings["n_members"]`` (those averaged).
        """
        self._check_fitted()
        if self.fit_mode_ == "rows":
            return np.mean([m.predict(X) for m in self.members_], axis=0)
        if on_failure is None:
            on_failure = getattr(self.members_[0], "on_failure", "raise")
        check_choice("on_failure", on_failure, ("raise", "flag"))
        configs = check_configurations(X)
        done = [_member_forecasts(m, configs) for m in self.members_]
        by_message: dict = {}
        for m, (_, caught) in enumerate(done):
            for category, message in caught:
                if not issubclass(category, RolloutWarning):
                    by_message.setdefault((category, message), []).append(m)
        for category, message in _alike(_grouped_warnings(by_message), len(self.members_)):
            warnings.warn(message, category, stacklevel=2)
        out = []
        for k, config in enumerate(configs):
            runs = [forecasts[k] for forecasts, _ in done]
            ok = [f for f in runs if f.rollout_status.ok]
            if not ok:
                if on_failure == "raise":
                    raise RolloutError(
                        f"every member of the averaged forecaster failed on configuration "
                        f"{k} ({configuration_label(config)}), the first with: "
                        f"{runs[0].rollout_status.cause}."
                    )
                out.append(runs[0])
                continue
            if len(ok) < len(runs):
                first = next(f for f in runs if not f.rollout_status.ok)
                warnings.warn(
                    f"{len(runs) - len(ok)} of the {len(runs)} members failed on "
                    f"configuration {k} ({configuration_label(config)}), the first with: "
                    f"{first.rollout_status.cause}; the forecast is "
                    + ("the other's." if len(ok) == 1 else f"the mean of the {len(ok)} others."),
                    RolloutWarning,
                    stacklevel=2,
                )
            out.append(mean_forecast(ok))
        return out

    def score(self, X, y=None) -> float:
        """Minus the mean RMSE over h0 of eq. 18 of the mean forecasts, as
        :meth:`CollapseForecaster.score <skgranular.CollapseForecaster.score>` gives it
        (the R^2 of the mean prediction in row mode).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
        y : array-like, default=None

        Returns
        -------
        float
        """
        self._check_fitted()
        if self.fit_mode_ == "rows":
            from sklearn.metrics import r2_score

            return float(r2_score(y, self.predict(X)))
        configs = check_configurations(X)
        forecasts = self.predict(configs, on_failure="flag")
        first = self.members_[0]
        if isinstance(first, TwoGridForecaster):
            references = first._references(configs)
        else:
            references = first._references(configs, first.pipeline_)
        return score_forecasts(rollout_rmse, forecasts, references)
