"""What the studies share: the paper's grid of epsilon and alpha, and their Markdown tables.

The columns of the split (train A = 0.5, 1.5; validate 0.625, 1.125; test 0.75, 1.0,
1.25; the sensitivity study's training columns 1.5, 2.5) come from
:mod:`skgranular.experiments` itself (``TRAIN``, ``VALIDATE``, ``TEST``,
``SENSITIVITY_TRAIN``), and so does the grid: the defaults of
:class:`~skgranular.experiments.ExperimentSettings`, which
:func:`~skgranular.experiments.choose_hyperparameters` searches at the paper's sizes.
A script in this folder imports this module as ``_common`` (run as
``python benchmarks/studies/NAME.py``, its folder is first on ``sys.path``).
"""

from __future__ import annotations

from pathlib import Path

from skgranular._progress import Progress, terminal_verbose
from skgranular.experiments import ExperimentSettings

#: The project's root: default outputs go under it, wherever the script is run from.
ROOT = Path(__file__).resolve().parents[2]
#: The paper's grid: epsilon in {3, 10, 30, 100} x alpha in {1e-6, 1e-4, 1e-2}.
EPSILONS = ExperimentSettings.paper().epsilons
ALPHAS = ExperimentSettings.paper().alphas


def add_quiet(parser) -> None:
    """``--quiet``: no progress bar.  Without it a study's long loop shows one on standard
    error when that is a terminal (the count, the time elapsed and left), and none when
    it is redirected; the results go to standard output either way."""
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def progress(args, total: int, desc: str, unit: str = "step") -> Progress:
    """The progress bar of a study's long loop, as :func:`add_quiet` says."""
    return Progress(total, desc, verbose=terminal_verbose(args.quiet), unit=unit)


def markdown_table(head, rows) -> str:
    """A Markdown table: the header ``head``, a rule, then one line per row of cells."""

    def line(cells):
        return "| " + " | ".join(cells) + " |"

    return "\n".join([line(head), "| --- " * len(head) + "|", *(line(r) for r in rows)])
