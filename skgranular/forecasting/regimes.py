"""Two grids: narrow columns forecast by a model of their own.

A learned one-step map lives on one grid.  A cell fine enough for the tall, narrow
columns of a data set is finer than the data of its short, wide columns (their bins are
coarser in the scaled units, where the column height is one), and a cell that suits the
wide columns leaves a tall column one or two cells wide, too few for its collapse to be
learned (:doc:`/dem`).  :class:`TwoGridForecaster` keeps two
:class:`~skgranular.CollapseForecaster` objects: ``wide``, fitted on every column, and
``narrow``, fitted on the columns at most ``narrow_training_width`` wide, on a grid of
its own; a column at most ``narrow_width`` wide is forecast by ``narrow``, any other by
``wide``.  :func:`~skgranular.fit_recipe` builds one when its folds say the second grid
forecasts a narrow training column better, and hands it the columns at most as wide as
that one.

Examples
--------
>>> from skgranular import CollapseForecaster
>>> from skgranular.forecasting.forecaster import rbf_pipeline
>>> from skgranular.core.scaling import column_width_from_aspect_ratio
>>> from skgranular.forecasting.regimes import TwoGridForecaster
>>> coarse = CollapseForecaster(rbf_pipeline("conservative", dx=0.04, dt=0.02,
...                                          n_centers=600, epsilon=3.0))
>>> fine = CollapseForecaster(rbf_pipeline("conservative", dx=0.02, dt=0.02,
...                                        n_centers=600, epsilon=3.0))
>>> model = TwoGridForecaster(coarse, fine,
...                           narrow_width=float(column_width_from_aspect_ratio(1.25)),
...                           narrow_training_width=float(column_width_from_aspect_ratio(1.0)))
>>> model = model.fit([0.5, 1.0, 2.0])
>>> model.models_for([0.75, 1.5])
['wide', 'narrow']
>>> [round(forecast.dx, 3) for forecast in model.predict([0.75, 1.5])]
[0.04, 0.02]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError

from skgranular._validation import check_real
from skgranular.exceptions import warn
from skgranular.forecasting.configurations import check_configurations
from skgranular.forecasting.forecaster import (
    CollapseForecaster,
    _copy_feature_names,
    explicit_defaults,
    model_width,
)
from skgranular.metrics import rollout_rmse, score_forecasts

if TYPE_CHECKING:
    from skgranular.core.trajectory import CollapseTrajectory

__all__ = ["TwoGridForecaster"]


class TwoGridForecaster(BaseEstimator):
    """Forecast narrow columns on a grid of their own, the others on a coarser one.

    Parameters
    ----------
    wide : CollapseForecaster, default=None
        Fitted on every training column; forecasts the columns wider than
        ``narrow_width``.  None: ``CollapseForecaster()``.
    narrow : CollapseForecaster, default=None
        Fitted on the training columns at most ``narrow_training_width`` wide;
        forecasts the columns at most ``narrow_width`` wide.  None:
        ``CollapseForecaster()``.
    narrow_width : float or None, default=None
        The scaled width ``L`` (in the wide model's units: those of its
        ``friction_angles``, else the data's) at or below which a column is forecast by
        the narrow part.  None: no column is, and the forecaster is ``wide`` alone.
    narrow_training_width : float or None, default=None
        The scaled width at or below which a training column trains the narrow part
        (as well as the wide one).  None: ``narrow_width``.

    Attributes
    ----------
    wide_, narrow_ : CollapseForecaster
        The fitted parts (``narrow_`` is None when no column is narrow, and in row
        mode).
    narrow_columns_ : ndarray of int
        Indices of the training configurations the narrow part was fitted on.
    n_features_in_ : int
        Features of a site row (those of ``wide_``).
    fit_mode_ : {"configurations", "rows"}
        As :class:`~skgranular.CollapseForecaster`'s; site rows hold no column width,
        so in row mode only ``wide_`` is fitted and used.
    recipe_ : dict
        Only on a model returned by :func:`~skgranular.fit_recipe`: the choice, its
        validation scores and every candidate (see its Returns).

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.regimes import TwoGridForecaster
    >>> rng = np.random.default_rng(0)
    >>> X, y = rng.normal(size=(60, 4)), rng.normal(size=(60, 2))
    >>> TwoGridForecaster().fit(X, y).predict(X).shape   # row mode: the wide part alone
    (60, 2)
    """

    def __init__(
        self,
        wide: CollapseForecaster | None = None,
        narrow: CollapseForecaster | None = None,
        narrow_width: float | None = None,
        narrow_training_width: float | None = None,
    ) -> None:
        self.wide = wide
        self.narrow = narrow
        self.narrow_width = narrow_width
        self.narrow_training_width = narrow_training_width

    def set_params(self, **params) -> TwoGridForecaster:
        """Set parameters; those of a default part (``wide__...`` with ``wide=None``, or
        ``narrow__...``) are set on ``CollapseForecaster()``, made explicit.

        Parameters
        ----------
        **params : dict
            Parameters by name, as for any scikit-learn estimator (``step__name`` for
            those of a nested estimator).

        Returns
        -------
        self : TwoGridForecaster
            This estimator.
        """
        defaults = {"wide": CollapseForecaster, "narrow": CollapseForecaster}
        explicit_defaults(self, params, defaults)
        return super().set_params(**params)

    def _part(self, name: str) -> CollapseForecaster:
        part = getattr(self, name)
        if part is None:
            return CollapseForecaster()
        if not isinstance(part, CollapseForecaster):
            raise TypeError(f"{name} must be a CollapseForecaster or None, got {part!r}.")
        return part

    def _check_params(self) -> None:
        self._part("wide")
        self._part("narrow")
        for name in ("narrow_width", "narrow_training_width"):
            if getattr(self, name) is not None:
                check_real(getattr(self, name), name)
        if self.narrow_width is None and self.narrow_training_width is not None:
            # without narrow_width no column is forecast by the narrow part, which would
            # then not be fitted at all: the width given would do nothing
            raise ValueError(
                f"narrow_training_width={self.narrow_training_width!r} was given without "
                "narrow_width, so no column would be forecast by the narrow part and it "
                "would not be fitted; give narrow_width too (the widest column the narrow "
                "part forecasts)."
            )

    def fit(self, X, y=None) -> TwoGridForecaster:
        """Fit the wide part on every configuration, the narrow one on the narrow ones.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            Configurations to learn from (aspect ratios are simulated with the bundled
            solver); with ``y`` (row mode), site rows.
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows (row mode: the wide part alone).

        Returns
        -------
        self : TwoGridForecaster
            The fitted estimator.
        """
        self._check_params()
        wide = clone(self._part("wide"))
        if y is not None:
            return self._with_parts(wide.fit(X, y), None, [], "rows")
        configs = check_configurations(X)
        wide = wide.fit(configs)
        widths = np.array([model_width(wide, c) for c in configs])
        bound = (
            self.narrow_width if self.narrow_training_width is None else self.narrow_training_width
        )
        narrow = (
            np.flatnonzero(widths <= float(bound))
            if self.narrow_width is not None
            else np.array([], dtype=int)
        )
        fitted = (
            clone(self._part("narrow")).fit([configs[k] for k in narrow]) if narrow.size else None
        )
        if self.narrow_width is not None and not narrow.size:
            warn(
                f"no training column is at most {float(bound):g} wide (scaled; the widths are "
                f"{', '.join(f'{w:.3g}' for w in sorted(widths))}), so the narrow part is not "
                f"fitted and the wide part forecasts every column, those at most "
                f"narrow_width={self.narrow_width!r} wide too.",
            )
        return self._with_parts(wide, fitted, narrow, "configurations")

    def _with_parts(self, wide, narrow, narrow_columns, mode: str) -> TwoGridForecaster:
        """Set the fitted attributes from fitted parts (``fit``, and
        :func:`~skgranular.fit_recipe`, which fits each part on its own prepared data)."""
        self.wide_, self.narrow_ = wide, narrow
        self.narrow_columns_ = np.asarray(narrow_columns, dtype=int)
        self.fit_mode_ = mode
        self.n_features_in_ = wide.n_features_in_
        _copy_feature_names(self, wide)
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "wide_"):
            raise NotFittedError(
                "This TwoGridForecaster instance is not fitted yet. Call 'fit' with "
                "appropriate arguments before using it."
            )

    def models_for(self, X) -> list[str]:
        """Which part forecasts each configuration: ``"narrow"`` or ``"wide"``.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.

        Returns
        -------
        list of str
        """
        self._check_fitted()
        configs = check_configurations(X)
        if self.narrow_ is None:
            return ["wide"] * len(configs)
        split = float(self.narrow_width)
        return ["narrow" if model_width(self.wide_, c) <= split else "wide" for c in configs]

    def predict(self, X, *, on_failure: str | None = None) -> list[CollapseTrajectory] | np.ndarray:
        """Forecast each configuration with its part (:meth:`models_for`).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            In row mode, site rows (the wide part predicts them).
        on_failure : {"raise", "flag"}, optional
            Overrides the parts' ``on_failure`` for this call.

        Returns
        -------
        list of CollapseTrajectory, or ndarray of shape (n_rows, 2) in row mode
            In the order of ``X``, each on its part's grid.
        """
        self._check_fitted()
        if self.fit_mode_ == "rows":
            return self.wide_.predict(X)
        configs = check_configurations(X)
        which = self.models_for(configs)
        out: list = [None] * len(configs)
        for name in ("wide", "narrow"):
            picked = [k for k, w in enumerate(which) if w == name]
            if picked:
                part = getattr(self, f"{name}_")
                forecasts = part.predict([configs[k] for k in picked], on_failure=on_failure)
                for k, forecast in zip(picked, forecasts, strict=True):
                    out[k] = forecast
        return out

    def score(self, X, y=None) -> float:
        """Minus the mean RMSE over h0 of eq. 18, as :meth:`CollapseForecaster.score
        <skgranular.CollapseForecaster.score>` gives it (the R^2 of the wide part in
        row mode).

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
            return self.wide_.score(X, y)
        return score_forecasts(rollout_rmse, *self.forecast_with_reference(X, on_failure="flag"))

    def forecast_with_reference(self, X, *, on_failure: str | None = None) -> tuple[list, list]:
        """Forecasts of configurations, each by its part, and the trajectories to compare
        them with (as :meth:`CollapseForecaster.forecast_with_reference
        <skgranular.CollapseForecaster.forecast_with_reference>`; the scorers of
        :mod:`skgranular.metrics` call it).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.
        on_failure : {"raise", "flag"}, optional
            Overrides the parts' ``on_failure`` for this call.

        Returns
        -------
        forecasts, references : list of CollapseTrajectory
        """
        self._check_fitted()
        configs = check_configurations(X)
        return self.predict(configs, on_failure=on_failure), self._references(configs)

    def _references(self, configs: list) -> list:
        """What each configuration's forecast is scored against, by its part."""
        references = []
        for config, name in zip(configs, self.models_for(configs), strict=True):
            part = getattr(self, f"{name}_")
            references.extend(part._references([config], part.pipeline_))
        return references
