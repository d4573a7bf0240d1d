"""Lazy attributes of a package (PEP 562): a name is imported from its module when it is
first read, so importing the package costs nothing until then.

The package root and :mod:`skgranular.core` are lazy so that ``skgranular --help`` (and
any import of a light module such as :mod:`skgranular.core.defaults`) does not import
scikit-learn, scipy or matplotlib.  Every name stays where it was:
``from skgranular import CollapseForecaster`` and ``skgranular.simulate_collapse`` import
their module on first use.

Examples
--------
>>> import skgranular
>>> skgranular.simulate_collapse.__module__
'skgranular.solver.simulate'
>>> "CollapseForecaster" in dir(skgranular)
True
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping


def attach(
    package: str, names: Mapping[str, Iterable[str]], submodules: Iterable[str] = ()
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping of str to iterable of str
        Each module (an absolute name) and the names the package takes from it.
    submodules : iterable of str
        Subpackages and modules read as attributes (``skgranular.core``), imported on
        first use.

    Returns
    -------
    __getattr__, __dir__
    """
    origin = {name: module for module, listed in names.items() for name in listed}
    submodules = frozenset(submodules)

    def __getattr__(name: str) -> object:
        if name in origin:
            value = getattr(importlib.import_module(origin[name]), name)
        elif name in submodules:
            value = importlib.import_module(f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        setattr(sys.modules[package], name, value)  # read once: later reads are plain
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(origin) | submodules)

    return __getattr__, __dir__
