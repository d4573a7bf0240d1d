"""Ctrl-C while a command runs, at any instant: remembered, so that it ends the command as
one line and exit status 130 even when the code it lands in loses it.

Python raises KeyboardInterrupt in whatever code runs when the signal arrives.  Code that
loses it is not rare while the numerics import: a callback whose errors are only printed
(the import system's module locks are weak references with callbacks) prints it as
"Exception ignored" and runs on, and numpy's import turns it into an ImportError.  So
:func:`handling_interrupts` records every SIGINT; :func:`checkpoint`, called by the
commands before they work and before they write, raises it again, and :func:`received`
tells ``main`` to report an error that followed one as the interruption it was.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["checkpoint", "forget", "handling_interrupts", "received"]

_received = False


def received() -> bool:
    """Whether Ctrl-C came since :func:`handling_interrupts` began."""
    return _received


def checkpoint() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came and was lost on the way."""
    if _received:
        raise KeyboardInterrupt


def _on_sigint(signum, frame):
    global _received
    _received = True
    raise KeyboardInterrupt


@contextmanager
def handling_interrupts() -> Iterator[None]:
    """Record SIGINT while the block runs, and keep the "Exception ignored" reports of
    KeyboardInterrupt quiet (the interruption is reported once, as one line).

    In a thread other than the main one, or when SIGINT is not Python's default handler
    (ignored, as in a background job, or the caller's own), nothing changes.
    """
    global _received
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    _received = False
    unraisablehook = sys.unraisablehook

    def quiet(unraisable) -> None:
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            unraisablehook(unraisable)

    try:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = quiet
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = unraisablehook
        _received = False


def forget() -> None:
    """Clear CPython's record of an unhandled Ctrl-C, once it is handled.

    CPython records a KeyboardInterrupt that escapes code run through its ``PyRun_*``
    functions (as some extension modules do while they import) and keeps the record when
    the interrupt is caught further up: ``python -m skgranular`` would then end by killing
    itself with SIGINT (exit status -2) instead of returning 130.  Running an empty string
    through the same functions clears the record.
    """
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"")
    except (ImportError, AttributeError, OSError):  # not CPython: nothing recorded
        pass
