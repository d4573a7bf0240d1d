"""The paper's experiments (Yang & Hambleton, Figs. 3-6), reproducible in one call each.

Every experiment returns a dict of numbers (JSON-ready) and, given an output folder,
writes its figure there.  By default :func:`reproduce` runs on coarse grids with
few centres (quick mode; timed in docs/reproduction.rst); ``full=True`` uses the
paper's sizes (dx = 0.01, dt = 0.005, 1e4 centres from about 1.4e5 Eulerian rows).
The figures are drawn by :mod:`skgranular.experiments.figures` and the tables by
:mod:`skgranular.experiments.tables`.

Epsilon and the ridge term are chosen with scikit-learn's own
:class:`~sklearn.model_selection.GridSearchCV`: fitted on the training columns
(A = 0.5 and 1.5) and scored (minus the RMSE of eq. 18) on two validation columns,
A = 0.625 and 1.125, that are not among the columns of any figure.

Beside the paper's two frameworks, :func:`reproduce` runs the best configuration of
this project's ablation (:data:`BEYOND_PAPER`), through the same grid search and the
same figures; the sensitivity study stays the paper's, Eulerian.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from skgranular._atomic import staged_folder
from skgranular._progress import Progress
from skgranular._validation import check_choice
from skgranular.experiments.paper import (
    _fitted,
    _sensitivity,
    generalisation,
    sensitivity,
    sweep_size,
    validation,
)
from skgranular.experiments.settings import ExperimentSettings
from skgranular.experiments.setup import (
    BEYOND_PAPER,
    PAPER_FRAMEWORKS,
    REPRODUCED,
    SENSITIVITY_TRAIN,
    TEST,
    TRAIN,
    VALIDATE,
    _choose_hyperparameters,
    beyond_paper,
    choose_hyperparameters,
    experiment_pipeline,
    grid_size,
)
from skgranular.experiments.tables import results_table
from skgranular.learning.frameworks import FRAMEWORKS

if TYPE_CHECKING:
    from joblib import Memory

__all__ = [
    "BEYOND_PAPER",
    "PAPER_FRAMEWORKS",
    "REPRODUCED",
    "SENSITIVITY_TRAIN",
    "TEST",
    "TRAIN",
    "VALIDATE",
    "ExperimentSettings",
    "choose_hyperparameters",
    "experiment_pipeline",
    "generalisation",
    "reproduce",
    "results_table",
    "sensitivity",
    "validation",
]


def reproduce(
    full: bool = False,
    output_dir: str | None = None,
    memory: str | os.PathLike | Memory | None = None,
    log: Callable[..., object] | None = print,
    settings: ExperimentSettings | None = None,
    frameworks: tuple[str, ...] = REPRODUCED,
    overwrite: bool = False,
    verbose: int = 0,
) -> dict:
    """Run every experiment; write figures, ``results.json`` and ``results.md``.

    The files are written together: into a hidden folder inside ``output_dir`` while
    the experiments run, and moved into ``output_dir`` (each by one rename, the
    results last) once they all are complete, so an interrupted run leaves
    ``output_dir`` as it was.

    Parameters
    ----------
    full : bool, default=False
        The paper's sizes (several minutes) instead of the quick mode's coarse ones.
        The command line's ``--full``.
    output_dir : str, optional
        Folder for the figures and tables; created if missing.  The command line's
        ``--output-dir``.
    memory : str or joblib.Memory, optional
        Cache of the simulations (pickles: use a folder only you write to).  The
        command line's ``--memory``.
    log : callable or None, default=print
        A message as each stage starts; ``None`` for silence.
    settings : ExperimentSettings, optional
        Sizes of your own, instead of those ``full`` picks.
    frameworks : tuple of str, default=("eulerian", "lagrangian", "conservative r3", "default")
        Registered frameworks or :data:`BEYOND_PAPER` configurations to run: by
        default the paper's two, then the best configuration of this project's
        ablation and ``CollapseForecaster()``'s (the same with 1000 chosen centres)
        beside them.
    overwrite : bool, default=False
        Whether to replace the files of an earlier run.  Without it, an ``output_dir``
        that already holds any of the files this writes is an error, raised before
        anything runs.  The command line's ``--force``.
    verbose : int, default=0
        Above 0, every step (a candidate of a grid search, a fit, an experiment, a
        point of the sensitivity sweeps) is counted on standard error with an estimate
        of the time left: a bar on a terminal, a line per step elsewhere
        (:mod:`skgranular._progress`).  The command line shows the bar on a terminal
        unless ``--quiet``, and nothing when standard error is not a terminal.

    Returns
    -------
    dict
        Everything measured; :func:`results_table` formats it.

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings, reproduce
    >>> results = reproduce(settings=ExperimentSettings.tiny(), log=None)
    >>> [name for name in results["generalisation"] if not name.endswith("_seconds")]
    ['eulerian', 'lagrangian', 'conservative r3', 'default']
    """
    for name in frameworks:
        check_choice("frameworks[...]", name, (*FRAMEWORKS, *BEYOND_PAPER))
    log = log or (lambda *a, **k: None)
    mode = "custom" if settings is not None else ("paper" if full else "quick")
    if settings is None:
        settings = ExperimentSettings.paper() if full else ExperimentSettings.quick()
    outputs = [
        "fig3_validation.png",
        "fig4_generalisation.png",
        "fig5_dx.png",
        "fig6_dt.png",
        "results.json",
        "results.md",
    ]
    hint = "pass overwrite=True (on the command line, --force)"
    staged = staged_folder(
        output_dir, outputs, overwrite, hint=hint, last=("results.json", "results.md")
    )
    # each framework's grid and its fit, the two forecast experiments, the sweeps (and
    # the Eulerian grid they take their epsilon and alpha from, when it is not run)
    steps = len(frameworks) * (grid_size(settings) + 1) + 2 + sweep_size(settings)
    steps += 0 if "eulerian" in frameworks else grid_size(settings)
    with staged as staging, Progress(steps, "reproduce", verbose=verbose) as progress:
        return _reproduce(mode, settings, frameworks, staging, memory, log, progress)


def _reproduce(mode, settings, frameworks, output_dir, memory, log, progress) -> dict:
    """The body of :func:`reproduce`, writing into the staging folder ``output_dir``."""
    start = time.perf_counter()
    n_stages = len(frameworks) + 3

    def stage(k, what):
        progress.write(f"[{k}/{n_stages}] {what} ({time.perf_counter() - start:.0f} s)", log)

    results: dict = {"mode": mode, "settings": settings.__dict__}
    results["beyond_paper"] = {}
    for name in (n for n in frameworks if n in BEYOND_PAPER):
        framework, params, regressor = beyond_paper(name)
        results["beyond_paper"][name] = {"framework": framework, **params, **regressor}
    chosen, forecasters = {}, {}
    for k, name in enumerate(frameworks, 1):
        stage(k, f"grid search of epsilon and alpha, {name} framework")
        chosen[name] = _choose_hyperparameters(name, settings, memory, progress)
        forecasters[name], fit_seconds = _fitted(name, settings, chosen[name], memory)
        progress.update(what=f"fit, {name}")
        chosen[name]["fit_seconds"] = fit_seconds
        chosen[name]["n_training_rows"] = forecasters[name].n_training_rows_
    results["hyperparameters"] = chosen
    stage(n_stages - 2, "validation, Fig. 3")
    results["validation"] = validation(forecasters, output_dir)
    progress.update(what="validation")
    stage(n_stages - 1, "generalisation, Fig. 4")
    results["generalisation"] = generalisation(forecasters, output_dir)
    progress.update(what="generalisation")
    stage(n_stages, "sensitivity to dx and dt, Figs. 5-6")
    eulerian = chosen.get("eulerian") or _choose_hyperparameters(
        "eulerian", settings, memory, progress
    )
    results["sensitivity"] = _sensitivity(
        settings, eulerian, memory, output_dir, "eulerian", 1, None, progress
    )
    results["seconds"] = time.perf_counter() - start
    progress.write(f"done in {results['seconds']:.0f} s", log)
    if output_dir is not None:
        with open(os.path.join(output_dir, "results.json"), "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=2, default=float)
        with open(os.path.join(output_dir, "results.md"), "w", encoding="utf-8") as fh:
            fh.write(results_table(results))
    return results
