"""The module paths of skgranular 0.1's flat layout, kept working.

Before the package was cut into layers its modules sat side by side
(``skgranular.forecaster``, ``skgranular.frameworks.eulerian``, ...).  Code that imports
them, and model files that name their classes by them, still work: each old path is
the module that now holds its contents, registered under the old name as well (no copy,
no second class: ``skgranular.forecaster.CollapseForecaster is
skgranular.forecasting.forecaster.CollapseForecaster``).  New code should import from
the package root or the new paths.

The package root is lazy (``skgranular/_lazy.py``), so nothing is registered until an old
path is first imported (``import skgranular.forecaster``, a pickle naming one, or
``skgranular.forecaster`` read as an attribute): :func:`register` puts a finder on
``sys.meta_path`` that then runs :func:`install`, which registers them all.

Examples
--------
>>> import skgranular.forecaster, skgranular.forecasting.forecaster
>>> skgranular.forecaster is skgranular.forecasting.forecaster
True
"""

from __future__ import annotations

import importlib
import sys

#: Old module path -> the module that holds its contents now.
MOVED = {
    "skgranular.defaults": "skgranular.core.defaults",
    "skgranular.scaling": "skgranular.core.scaling",
    "skgranular.quantities": "skgranular.core.quantities",
    "skgranular.physical": "skgranular.core.physical",
    "skgranular.trajectory": "skgranular.core.trajectory",
    "skgranular._npz": "skgranular.core._npz",
    "skgranular._resample": "skgranular.core._resample",
    "skgranular._profile_files": "skgranular.io._profile_files",
    "skgranular.dem": "skgranular.io.dem",
    "skgranular.denoise": "skgranular.io.denoise",
    "skgranular._finite_volume": "skgranular.solver._finite_volume",
    "skgranular._limits": "skgranular.solver._limits",
    "skgranular.regressor": "skgranular.learning.regressor",
    "skgranular._rbf": "skgranular.learning._rbf",
    "skgranular.frameworks": "skgranular.learning.frameworks",
    "skgranular.frameworks.base": "skgranular.learning.frameworks.base",
    "skgranular.frameworks.conservative": "skgranular.learning.frameworks.conservative",
    "skgranular.frameworks.docstrings": "skgranular.learning.frameworks.docstrings",
    "skgranular.frameworks.eulerian": "skgranular.learning.frameworks.eulerian",
    "skgranular.frameworks.lagrangian": "skgranular.learning.frameworks.lagrangian",
    "skgranular.frameworks.state": "skgranular.learning.frameworks.state",
    "skgranular.configurations": "skgranular.forecasting.configurations",
    "skgranular.ensemble": "skgranular.forecasting.ensemble",
    "skgranular.ensemble_forecast": "skgranular.forecasting.ensemble_forecast",
    "skgranular.extrapolation": "skgranular.forecasting.extrapolation",
    "skgranular.forecaster": "skgranular.forecasting.forecaster",
    "skgranular.guards": "skgranular.forecasting.guards",
    "skgranular.rollout": "skgranular.forecasting.rollout",
    "skgranular.search": "skgranular.forecasting.search",
}


def install() -> None:
    """Register every old path in ``sys.modules`` and on its parent package."""
    for old, new in MOVED.items():
        module = importlib.import_module(new)
        sys.modules.setdefault(old, module)
        parent, _, name = old.rpartition(".")
        setattr(sys.modules[parent], name, module)


class _OldPathFinder:
    """Finds an old path (a key of :data:`MOVED`): its module is the new one, and
    importing it registers every old path (:func:`install`)."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        from importlib.machinery import ModuleSpec

        return ModuleSpec(fullname, self)

    def create_module(self, spec):
        # the new module itself, not a copy: its attributes are kept as they are
        return importlib.import_module(MOVED[spec.name])

    def exec_module(self, module) -> None:
        install()


def register() -> None:
    """Let the old paths import: put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(finder, _OldPathFinder) for finder in sys.meta_path):
        sys.meta_path.append(_OldPathFinder())
