"""Progress of long work: a bar with the time left on a terminal, plain lines or nothing
elsewhere.

Every long loop of the package (the experiments of :func:`~skgranular.experiments.reproduce`,
the members of :class:`~skgranular.CollapseEnsemble`, the candidates of
:func:`~skgranular.forecasting.recipe.fit_recipe`) and of the benchmark scripts counts its
steps with one :class:`Progress`, which follows scikit-learn's ``verbose``:

- ``verbose=0`` (the default of library calls): nothing is written.
- ``verbose > 0`` on a terminal: a bar (tqdm's) on standard error, with the count, the
  time elapsed and an estimate of the time left, redrawn in place.
- ``verbose > 0`` elsewhere (a file, a pipe, a notebook): one plain line per step, as
  scikit-learn's verbose messages are, naming the count and the same estimate.

A command run from a shell (``skgranular``, the benchmark scripts) shows the bar on a
terminal and stays silent otherwise and with ``--quiet``: it passes
:func:`terminal_verbose`.  The estimate assumes the steps left take as long as those
done.  tqdm is imported only when a bar is drawn.

Examples
--------
>>> import io
>>> from skgranular._progress import Progress
>>> log = io.StringIO()   # not a terminal: plain lines
>>> with Progress(2, "members", verbose=1, file=log) as progress:
...     progress.update(what="member 0")
...     progress.update(what="member 1")
>>> print(log.getvalue())   # doctest: +ELLIPSIS
[members] 1/2 member 0 (0:00 elapsed, about 0:00 left)
[members] 2/2 member 1 (0:00 elapsed, about 0:00 left)
>>> with Progress(2, "members", verbose=0, file=log) as progress:
...     progress.update()
>>> log.getvalue().count("\\n")   # verbose=0: nothing more
2
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

__all__ = ["Progress", "iterate", "terminal_verbose"]

T = TypeVar("T")


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


def terminal_verbose(quiet: bool = False, file=None) -> int:
    """The ``verbose`` of a command run from a shell: 1 when ``file`` (standard error)
    is a terminal and not ``quiet``, else 0, so that a redirected run writes no progress.

    Examples
    --------
    >>> import io
    >>> from skgranular._progress import terminal_verbose
    >>> terminal_verbose(file=io.StringIO())
    0
    """
    return int(not quiet and _is_terminal(sys.stderr if file is None else file))


def _clock(seconds: float) -> str:
    """``m:ss``, or ``h:mm:ss`` from an hour on."""
    s = max(0, round(seconds))
    hours, s = divmod(s, 3600)
    minutes, s = divmod(s, 60)
    return f"{hours}:{minutes:02d}:{s:02d}" if hours else f"{minutes}:{s:02d}"


class Progress:
    """The steps of one piece of long work, counted on ``file``.

    Parameters
    ----------
    total : int
        Steps the work will take (:meth:`extend` adds more once they are known).
    desc : str
        What the work is, the bar's label.
    verbose : int, default=0
        0: write nothing; above 0: a bar on a terminal, a line per step elsewhere.
    file : file-like, default=None
        Where to write; standard error (as it is at construction) for None.
    unit : str, default="step"
        What a step is, in the bar's rate.
    """

    def __init__(
        self, total: int, desc: str, *, verbose: int = 0, file=None, unit: str = "step"
    ) -> None:
        self.total = int(total)
        self.desc = desc
        self.n = 0
        self.file = sys.stderr if file is None else file
        self.enabled = bool(verbose) and verbose > 0
        self._start = time.perf_counter()
        self._bar = None
        if self.enabled and _is_terminal(self.file):
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                desc=desc,
                file=self.file,
                unit=unit,
                dynamic_ncols=True,
                disable=False,
            )

    def update(self, n: int = 1, what: str | None = None) -> None:
        """Count ``n`` steps done; ``what`` names the last of them."""
        self.n += n
        if self._bar is not None:
            if what:
                self._bar.set_postfix_str(what, refresh=False)
            self._bar.update(n)
        elif self.enabled:
            elapsed = time.perf_counter() - self._start
            left = elapsed / self.n * max(self.total - self.n, 0) if self.n else 0.0
            label = f" {what}" if what else ""
            print(
                f"[{self.desc}] {self.n}/{self.total}{label} "
                f"({_clock(elapsed)} elapsed, about {_clock(left)} left)",
                file=self.file,
                flush=True,
            )

    def extend(self, n: int) -> None:
        """Add ``n`` steps to the total: work found as it runs."""
        self.total += int(n)
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.refresh()

    def write(self, message: str, log: Callable[[str], object] = print) -> None:
        """Pass ``message`` to ``log`` (``print``: standard output) without breaking the
        bar: it is cleared first and redrawn after."""
        if self._bar is None:
            log(message)
            return
        with self._bar.external_write_mode(file=self.file):
            log(message)

    def close(self) -> None:
        """Finish the bar (left on the terminal with the total time)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self.enabled = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iterate(
    items: Iterable[T],
    desc: str,
    *,
    verbose: int = 0,
    file=None,
    total: int | None = None,
    label: Callable[[T], str] | None = None,
) -> Iterator[T]:
    """Yield ``items``, counting each on a :class:`Progress` once the caller is done
    with it; ``label(item)`` names it.

    Examples
    --------
    >>> import io
    >>> from skgranular._progress import iterate
    >>> log = io.StringIO()
    >>> [x * x for x in iterate([1, 2, 3], "squares", verbose=1, file=log)]
    [1, 4, 9]
    >>> log.getvalue().splitlines()[-1].startswith("[squares] 3/3 (")
    True
    """
    if total is None:
        items = list(items)
        total = len(items)
    with Progress(total, desc, verbose=verbose, file=file) as progress:
        for item in items:
            yield item
            progress.update(what=None if label is None else label(item))
