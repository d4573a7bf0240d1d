"""What a framework advances and what one step of it gives back.

:class:`FrameworkState` is the state of a rollout (points, heights, velocities);
:class:`StepResult` is one step's outcome as the guards read it; and
:class:`PredictionCache` keeps the previous step's predictions of one rollout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FrameworkState", "PredictionCache", "StepResult", "predict_targets"]


@dataclass
class FrameworkState:
    """The state a framework advances: points, their heights and velocities.

    Parameters
    ----------
    t : float
        Time of the state.
    x : ndarray of shape (n_points,)
        Positions: the fixed points ``X_i`` (Eulerian) or the material points
        (Lagrangian).
    h, u : ndarray of shape (n_points,)
        Height and velocity at the points.

    Examples
    --------
    >>> from skgranular import EulerianStencilTransformer
    >>> state = EulerianStencilTransformer(dx=0.125).initial_state(0.5)
    >>> state.t, state.h[:5].tolist()
    (0.0, [1.0, 1.0, 1.0, 1.0, 0.0])
    """

    t: float
    x: np.ndarray
    h: np.ndarray
    u: np.ndarray


@dataclass
class StepResult:
    """What one step of a framework gives the rollout: the new state, the heights the
    model predicted at every site (zero at dry sites) and which sites were wet.

    Parameters
    ----------
    state : FrameworkState
        The state after the step.
    predicted_heights : ndarray of shape (n_sites,)
        The heights the model predicted (before any clipping at zero); zero at dry sites.
    wet : ndarray of bool of shape (n_sites,)
        Which sites were wet.

    Examples
    --------
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.learning.frameworks import StepResult
    >>> class NoChange:  # a 'model' that predicts the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> result = stencil.advance(stencil.initial_state(0.5), NoChange())
    >>> isinstance(result, StepResult), result.state.h[:5].tolist()
    (True, [1.0, 1.0, 1.0, 1.0, 0.0])
    """

    state: FrameworkState
    predicted_heights: np.ndarray
    wet: np.ndarray


class PredictionCache:
    """Predictions of the previous step of one rollout, by site.

    A site whose stencil is exactly what it was at the previous step reuses its
    previous prediction: the model is deterministic, so the answer is the same,
    and resting material costs nothing.

    Examples
    --------
    >>> from skgranular.learning.frameworks import PredictionCache
    >>> PredictionCache().rows is None
    True
    """

    def __init__(self) -> None:
        self.rows: np.ndarray | None = None
        self.wet: np.ndarray | None = None
        self.pred: np.ndarray | None = None

    def predict(self, predictor, rows: np.ndarray, wet: np.ndarray) -> np.ndarray:
        """Predictions ``(h, u)`` of the wet sites, zero at dry ones.

        Parameters
        ----------
        predictor : object
            Fitted; its ``predict`` takes site rows and returns two targets per row.
        rows : ndarray of shape (n_sites, n_site_columns)
            This step's site rows.
        wet : ndarray of bool of shape (n_sites,)
            Which sites are wet.

        Returns
        -------
        ndarray of shape (n_sites, 2)

        Raises
        ------
        ValueError
            If the model does not predict two targets per row.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular.learning.frameworks import PredictionCache
        >>> class Centre:
        ...     def predict(self, rows):
        ...         return rows[:, [1, 4]]
        >>> rows = np.array([[1.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
        >>> PredictionCache().predict(Centre(), rows, np.array([True, False])).tolist()
        [[1.0, 0.0], [0.0, 0.0]]
        """
        pred = np.zeros((rows.shape[0], 2))
        todo = wet.copy()
        if self.rows is not None and self.rows.shape == rows.shape:
            same = wet & self.wet & np.all(rows == self.rows, axis=1)
            pred[same] = self.pred[same]
            todo &= ~same
        if todo.any():
            pred[todo] = predict_targets(predictor, rows[todo])
        self.rows, self.wet, self.pred = rows, wet, pred
        return pred


def predict_targets(predictor, rows: np.ndarray) -> np.ndarray:
    """``predictor.predict(rows)``, checked to give two targets per row."""
    pred = np.asarray(predictor.predict(rows), dtype=float)
    if pred.ndim != 2 or pred.shape != (rows.shape[0], 2):
        raise ValueError(
            "the model must predict two targets (h_next, u_next) per site row, "
            f"got predictions of shape {pred.shape} for {rows.shape[0]} rows."
        )
    return pred
