"""Data-collection frameworks: how trajectories become one-step regression rows.

Each framework is a :class:`StencilFramework` (``base.py`` states the contract) in
a module of its own, registered here by name.  The forecaster, the command line
and the experiments read :data:`FRAMEWORKS`; a new framework is one new module
plus one :func:`register_framework` line below (or a call from user code).

Examples
--------
>>> from skgranular.learning.frameworks import FRAMEWORKS
>>> sorted(FRAMEWORKS)
['conservative', 'eulerian', 'lagrangian']
"""

from __future__ import annotations

from skgranular.learning.frameworks.base import StencilFramework, framework_docstring
from skgranular.learning.frameworks.conservative import ConservativeStencilTransformer
from skgranular.learning.frameworks.eulerian import EulerianStencilTransformer
from skgranular.learning.frameworks.lagrangian import LagrangianStencilTransformer
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache, StepResult
from skgranular.solver.fluxes import (  # noqa: F401 (their skgranular 0.1 path)
    hll_flux,
    rusanov_flux,
    solver_step,
    substepped_rusanov_flux,
)

__all__ = [
    "FRAMEWORKS",
    "ConservativeStencilTransformer",
    "EulerianStencilTransformer",
    "FrameworkState",
    "LagrangianStencilTransformer",
    "PredictionCache",
    "StencilFramework",
    "StepResult",
    "framework_docstring",
    "register_framework",
    "unregister_framework",
]

#: Registered frameworks by name (the CLI's ``--framework`` choices).
FRAMEWORKS: dict[str, type[StencilFramework]] = {}


def register_framework(name: str, cls: type[StencilFramework]) -> type[StencilFramework]:
    """Make a framework class known by ``name`` to the forecaster, CLI and experiments.

    Parameters
    ----------
    name : str
        Registry key, as given to ``skgranular fit --framework``.
    cls : subclass of StencilFramework
        The framework.

    Returns
    -------
    cls
        Unchanged, so the function also serves as a decorator's body.

    Examples
    --------
    >>> from skgranular.learning.frameworks import (EulerianStencilTransformer, FRAMEWORKS,
    ...                                    register_framework, unregister_framework)
    >>> class Coarse(EulerianStencilTransformer):
    ...     pass
    >>> _ = register_framework("coarse", Coarse)
    >>> "coarse" in FRAMEWORKS
    True
    >>> unregister_framework("coarse")
    """
    if not (isinstance(cls, type) and issubclass(cls, StencilFramework)):
        raise TypeError(f"cls must be a subclass of StencilFramework, got {cls!r}.")
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"name must be an identifier-like string, got {name!r}.")
    if name in FRAMEWORKS and FRAMEWORKS[name] is not cls:
        raise ValueError(f"a framework named {name!r} is already registered.")
    FRAMEWORKS[name] = cls
    return cls


def unregister_framework(name: str) -> None:
    """Forget the framework registered as ``name``.

    Parameters
    ----------
    name : str
        A registry key of :data:`FRAMEWORKS`.

    Raises
    ------
    KeyError
        If no framework is registered as ``name``.

    Examples
    --------
    >>> from skgranular.learning.frameworks import (EulerianStencilTransformer, FRAMEWORKS,
    ...                                    register_framework, unregister_framework)
    >>> _ = register_framework("fixed", EulerianStencilTransformer)
    >>> unregister_framework("fixed")
    >>> "fixed" in FRAMEWORKS
    False
    """
    if name not in FRAMEWORKS:
        raise KeyError(f"no framework named {name!r} is registered; known: {sorted(FRAMEWORKS)}.")
    del FRAMEWORKS[name]


register_framework("eulerian", EulerianStencilTransformer)
register_framework("lagrangian", LagrangianStencilTransformer)
register_framework("conservative", ConservativeStencilTransformer)
