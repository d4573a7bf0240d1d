"""Every warning and error skgranular raises, in one module at the bottom of the package.

Any layer may import from here without climbing (scikit-learn keeps its own in
``sklearn/exceptions.py`` for the same reason).  The public ones are also re-exported by
the package root, and each is still importable from the module that raises it.

Examples
--------
>>> from skgranular.exceptions import RolloutError, RolloutWarning
>>> issubclass(RolloutError, RuntimeError), issubclass(RolloutWarning, UserWarning)
(True, True)
"""

from __future__ import annotations

import os
import sys
import threading
import warnings

__all__ = [
    "DomainTooShortError",
    "DataMismatchWarning",
    "ExtrapolationWarning",
    "FailedSearchWarning",
    "IllConditionedWarning",
    "PoorFitWarning",
    "RolloutError",
    "RolloutWarning",
    "ShortReferenceWarning",
    "UnresolvedColumnError",
]


class RolloutError(RuntimeError):
    """A rollout went wrong: non-finite values, negative heights, mass drift or
    runaway growth.  The message names the configuration, the step and the cause.

    Examples
    --------
    >>> from skgranular import RolloutError
    >>> issubclass(RolloutError, RuntimeError)
    True
    """


class RolloutWarning(UserWarning):
    """A rollout was stopped early and returned flagged (``on_failure="flag"``).

    Examples
    --------
    >>> import warnings
    >>> from skgranular import RolloutWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", RolloutWarning)  # make flagged rollouts fatal
    """


class FailedSearchWarning(RolloutWarning):
    """Every candidate of a search had a rollout fail in at least one fold.

    Examples
    --------
    >>> from skgranular import RolloutWarning
    >>> from skgranular.exceptions import FailedSearchWarning
    >>> issubclass(FailedSearchWarning, RolloutWarning)   # filters on RolloutWarning apply
    True
    """


class DomainTooShortError(RuntimeError):
    """Raised when material reaches the far end of the computational domain.

    Examples
    --------
    >>> from skgranular import DomainTooShortError, simulate_collapse
    >>> try:
    ...     simulate_collapse(column_width=0.5, dx=0.01, domain_length=1.0)
    ... except DomainTooShortError as exc:
    ...     print(str(exc).split(";")[1].strip())
    give a larger domain_length.
    """


class IllConditionedWarning(UserWarning):
    """The RBF system is so ill-conditioned that its weights may be inaccurate.

    Examples
    --------
    >>> import numpy as np, warnings
    >>> from skgranular import IllConditionedWarning, MultiquadricRBFRegressor
    >>> X = np.random.default_rng(0).uniform(size=(100, 3))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = MultiquadricRBFRegressor(epsilon=1e-6, alpha=0.0).fit(X, X.sum(axis=1))
    >>> any(issubclass(w.category, IllConditionedWarning) for w in caught)
    True
    """


class PoorFitWarning(UserWarning):
    """The fitted RBF network misses its own training rows by more than ``fit_tolerance``.

    Examples
    --------
    >>> import numpy as np, warnings
    >>> from skgranular import MultiquadricRBFRegressor, PoorFitWarning
    >>> X = np.random.default_rng(0).uniform(size=(100, 2))
    >>> smooth = MultiquadricRBFRegressor(epsilon=1e-12, alpha=1e-2)  # kernel entries ~ 1
    >>> warnings.simplefilter("error", PoorFitWarning)
    >>> try:
    ...     smooth.fit(X, np.sin(5 * X[:, 0]))
    ... except PoorFitWarning as warning:
    ...     print(str(warning).split(" (")[0])
    the RBF network misses its own fitting rows by 0.9...
    >>> warnings.resetwarnings()
    """


class ExtrapolationWarning(UserWarning):
    """A forecast left the range of its training data: the column's scaled width, or
    too many of the stencil states the rollout visited.

    Examples
    --------
    >>> import warnings
    >>> from skgranular.exceptions import ExtrapolationWarning
    >>> warnings.simplefilter("error", ExtrapolationWarning)   # make extrapolation fatal
    >>> warnings.resetwarnings()
    """


class DataMismatchWarning(ExtrapolationWarning):
    """A forecast of a trajectory differs from the trajectory's own frames by more than
    the forecaster's ``error_tolerance``: the data move unlike the material it learned
    (an :class:`ExtrapolationWarning`, which filters of those catch).

    Examples
    --------
    >>> from skgranular.exceptions import DataMismatchWarning, ExtrapolationWarning
    >>> issubclass(DataMismatchWarning, ExtrapolationWarning)
    True
    """


class ShortReferenceWarning(UserWarning):
    """A reference ends before the forecast it scores, and is not known to be at rest:
    its last profile stands for the later times.

    Examples
    --------
    >>> from skgranular.exceptions import ShortReferenceWarning
    >>> issubclass(ShortReferenceWarning, UserWarning)
    True
    """


class UnresolvedColumnError(ValueError):
    """A column narrower than one of a forecaster's cells: on its grid the column would be
    a lower layer, not the column, so the forecaster refuses it (a ``ValueError``, which
    it was before it had a name of its own).

    Examples
    --------
    >>> from skgranular.exceptions import UnresolvedColumnError
    >>> issubclass(UnresolvedColumnError, ValueError)
    True
    """


#: The package's folder: a frame whose file lies in it is skgranular's own.
_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep
#: Packages whose frames between the user's call and skgranular's are passed over too
#: (a search's ``fit`` calls skgranular through them).
_PASSED_OVER = ("sklearn", "joblib")


#: The standard library's folders a worker's task starts from (a joblib or
#: multiprocessing process, a thread): there no line of the user's called skgranular.
_WORKER_FOLDERS = tuple(
    os.path.dirname(os.path.abspath(threading.__file__)) + os.sep + name
    for name in ("multiprocessing", "concurrent", "threading.py")
)


def _internal_folders() -> tuple[str, ...]:
    folders = [_PACKAGE]
    for name in _PASSED_OVER:
        module = sys.modules.get(name)  # not imported: none of its frames can be running
        if module is not None and getattr(module, "__file__", None):
            folders.append(os.path.dirname(os.path.abspath(module.__file__)) + os.sep)
    return tuple(folders)


def warn(message: str, category: type[Warning] = UserWarning) -> None:
    """``warnings.warn`` attributed to the first caller outside skgranular (and the
    scikit-learn and joblib frames between): the line of the user's code that led to it,
    however deep in the package it was raised, so a warning names that line and the
    ``"default"`` filter shows it once per line of the user's (``skip_file_prefixes``
    of Python 3.12, for the versions before it).

    Examples
    --------
    >>> import warnings
    >>> from skgranular.exceptions import warn
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warn("a message", UserWarning)
    >>> caught[0].filename.endswith("exceptions.py")
    False
    """
    internal = _internal_folders()
    frame, level = sys._getframe(1), 2
    while frame is not None and frame.f_code.co_filename.startswith(internal):
        frame, level = frame.f_back, level + 1
    if frame is None or frame.f_code.co_filename.startswith(_WORKER_FOLDERS):
        level = 2  # a worker process's or thread's task: no caller of the user's, the line
    warnings.warn(message, category, stacklevel=level)
