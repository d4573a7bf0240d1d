"""What learns the one-step map: data-collection frameworks and the regressor.

- ``frameworks/``: how trajectories become one-step rows and how a step is rolled
  (``base.py`` is the contract; one module per framework; the registry in ``__init__``);
- ``regressor.py``: :class:`~skgranular.MultiquadricRBFRegressor` (over ``_rbf.py``, the
  compiled kernels and factorisations).

A new framework is a module in ``frameworks/`` and one registry line; a new regressor is
any scikit-learn regressor in the pipeline, or a module beside ``regressor.py``.
"""

from skgranular.learning.frameworks import (
    FRAMEWORKS,
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    StencilFramework,
)
from skgranular.learning.regressor import MultiquadricRBFRegressor

__all__ = [
    "FRAMEWORKS",
    "ConservativeStencilTransformer",
    "EulerianStencilTransformer",
    "LagrangianStencilTransformer",
    "MultiquadricRBFRegressor",
    "StencilFramework",
]
