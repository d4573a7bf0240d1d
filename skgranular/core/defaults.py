"""Facts and defaults that several parts of skgranular share, written once.

The collapse time and runout come from the model itself: in the scaled units of
eq. 3 the front of any column moves as ``x_f = L + 2 t - t^2 / 2`` and stops at
``t = 2``, a distance 2 beyond the gate (Kerswell 2005).  The default domain of a
solver run or a rollout holds that runout with a margin.  The paper's pipeline has
epsilon and alpha from this project's grid search (docs/reproduction.rst); the
forecaster's default pipeline is the most accurate configuration of this project's
ablation, with chosen centres.

Examples
--------
>>> from skgranular.core.defaults import COLLAPSE_TIME, default_domain_length
>>> COLLAPSE_TIME
2.0
>>> round(default_domain_length(0.5, dx=0.01), 6)
3.0
"""

from __future__ import annotations

__all__ = [
    "COLLAPSE_TIME",
    "FRONT_THRESHOLD",
    "PAPER_PIPELINE",
    "PIPELINE_DEFAULTS",
    "REST_TOLERANCE",
    "RUNOUT",
    "default_domain_length",
]

#: Time at which a collapsing column comes to rest, in scaled units.
COLLAPSE_TIME = 2.0
#: Distance the front runs beyond the gate before it stops, in scaled units.
RUNOUT = 2.0
#: Default height threshold of the front, as a fraction of the initial column height:
#: the front of a profile is the far face of its last cell at least this high.
FRONT_THRESHOLD = 1e-2
#: Default speed below which a wet sample counts as at rest.
REST_TOLERANCE = 1e-3

#: Relative margin and fixed margin beyond the runout of the default domain.
DOMAIN_MARGIN = 1.15
DOMAIN_PAD = 0.1
#: Extra cells at the far end of the default domain.
DOMAIN_PAD_CELLS = 10

#: The paper's pipeline (its Eulerian framework; the Lagrangian one takes the same
#: sizes): framework, its spacing and step, and the regressor's epsilon, number of
#: centres and ridge term from this project's grid search, centres drawn at random.
PAPER_PIPELINE = {
    "framework": "eulerian",
    "dx": 0.01,
    "dt": 0.005,
    "epsilon": 10.0,
    "n_centers": 10_000,
    "alpha": 1e-4,
    "center_selection": "random",
    "framework_params": {},
}

#: ``CollapseForecaster()``'s pipeline (read by the forecaster and the CLI): the
#: conservative framework correcting a Rusanov flux with a stencil of radius 3, and
#: 1000 centres chosen by farthest-point sampling, epsilon and alpha chosen on the
#: validation columns only (docs/what_we_tried.rst, "Fewer, better centres").  On the
#: generalisation setup it forecasts with RMSE/h0 0.0022 against the paper pipeline's
#: 0.0117, from a tenth of the kernel work of 1e4 random centres.
PIPELINE_DEFAULTS = {
    "framework": "conservative",
    "dx": 0.01,
    "dt": 0.005,
    "epsilon": 1.0,
    "n_centers": 1000,
    "alpha": 1e-6,
    "center_selection": "farthest",
    "framework_params": {"radius": 3, "flux_baseline": "rusanov"},
}


def default_domain_length(column_width: float, dx: float, advance: float = RUNOUT) -> float:
    """Length of a domain that holds a column's runout with a margin.

    ``L + 1.15 advance + 0.1 + 10 dx``: the front advances by ``advance``
    (the runout 2 for a run to rest) beyond the gate at ``L``.

    Parameters
    ----------
    column_width : float
        Initial width L of the column, scaled units.
    dx : float
        Cell size or point spacing.
    advance : float, default=2.0
        How far the front moves beyond the gate.

    Returns
    -------
    float
        The domain's length, in the units of ``column_width``.

    Examples
    --------
    >>> from skgranular.core.defaults import default_domain_length
    >>> round(default_domain_length(0.5, dx=0.01), 12)   # 0.5 + 2.3 + 0.1 + 0.1
    3.0
    """
    return column_width + advance * DOMAIN_MARGIN + DOMAIN_PAD + DOMAIN_PAD_CELLS * dx
