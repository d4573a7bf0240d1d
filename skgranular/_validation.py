"""Argument checks shared by every public entry point (private).

Messages name the argument, the value and what was expected, in scikit-learn's
``check_scalar`` wording where it applies.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from sklearn.utils import check_random_state, check_scalar

__all__ = [
    "check_choice",
    "check_exactly_one",
    "check_not_bool",
    "check_params",
    "check_positive",
    "check_real",
    "check_seed",
]


def check_real(
    value: Any,
    name: str,
    *,
    min_val: float = 0.0,
    include_min: bool = False,
    integral: bool = False,
) -> Any:
    """A finite real (or integer) above ``min_val`` (or at it, with ``include_min``);
    not a bool (``check_scalar`` takes ``True`` for the number 1)."""
    check_not_bool(name, value)
    check_scalar(
        value,
        name,
        numbers.Integral if integral else numbers.Real,
        min_val=min_val,
        include_boundaries="left" if include_min else "neither",
    )
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}.")
    return value


def check_params(obj: Any, names: tuple[str, ...], **kwargs: Any) -> None:
    """:func:`check_real` on each of the named attributes of ``obj``."""
    for name in names:
        check_real(getattr(obj, name), name, **kwargs)


def check_not_bool(name: str, value: Any) -> None:
    """Refuse a bool or a string where a number is taken: ``True`` would count as 1 and
    ``"0.2"`` would be converted, silently."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}.")


def check_positive(name: str, value: Any) -> float:
    """A positive finite number, converted to float (for plain-function arguments);
    bools and strings are refused, not converted."""
    check_not_bool(name, value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}.") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}.")
    return v


def check_choice(name: str, value: Any, choices) -> Any:
    """One of ``choices``."""
    if value not in choices:
        listed = " or ".join(repr(c) for c in choices)
        raise ValueError(f"{name} must be {listed}, got {value!r}.")
    return value


def check_exactly_one(**named: Any) -> str:
    """The name of the one argument that is not None; an error unless exactly one is."""
    given = [k for k, v in named.items() if v is not None]
    if len(given) != 1:
        got = " and ".join(f"{k}={v!r}" for k, v in named.items())
        raise ValueError(f"give exactly one of {' and '.join(named)}, got {got}.")
    return given[0]


def check_seed(name: str, value: Any) -> np.random.RandomState:
    """:func:`sklearn.utils.check_random_state`, whose errors then name the argument: for
    ``-1`` or ``2**40`` numpy says only ``Seed must be between 0 and 2**32 - 1``."""
    try:
        return check_random_state(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} must be None, an integer from 0 to 2**32 - 1 or a "
            f"numpy.random.RandomState, got {type(value).__name__} {value!r} ({exc})."
        ) from None
