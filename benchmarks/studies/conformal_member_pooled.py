"""Does pooling the scores of the member pairing bring its coverage to nominal?

``pairing="member"`` (the default) over-covers on the solver's columns: about 0.99 of
the held-out runouts inside the 90 % interval over draws of the training columns
(``conformal_draws.py``).  Its paired value of calibration column ``j`` on a new column
errs by about ``D_j - eta_f``: ``D_j`` the error the members of ``j``'s fold share on
``j``, ``eta_f`` the error they share on the new column.  Its scores
``|v_j - median of the other v|`` therefore measure the error of *one* fold's forecast,
while the interval's centre, the median of every ``v_j``, pools the ``F`` folds' errors
``eta_f`` and errs less.  ``pairing="fold-pooled"`` scores the pooled error for the
fold pairing; this study tries the same scores on the member pairing's centre
("member-pooled": each column's residual against its fold-mates' mean, times the pooling
factor measured on the probe columns or ``1 / sqrt(F)``), beside the calibrations it
would replace.

It runs the *selection* draws of ``conformal_draws.py`` only (seeds 0 to 7, the same
training and held-out columns and ensembles), on which that study's fixed rule chooses
a default: a variant that does not come closer to nominal there than the rule's choice
is not a candidate, and the report draws are left unseen.

    python benchmarks/studies/conformal_member_pooled.py     # 6-9 min on 2 cores
    python benchmarks/studies/conformal_member_pooled.py --quick   # 2 draws

Writes ``conformal_member_pooled.json`` into ``--output-dir`` (default
``docs/figures/calibration``) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import fields

import numpy as np
from _common import ROOT, add_quiet, markdown_table, progress
from conformal import LEVELS, QUANTITIES
from conformal_draws import SELECTION, calibration, run_draw, summary

from skgranular.forecasting.conformal import ConformalCalibration, finite_sample_quantile


class MemberPooled(ConformalCalibration):
    """``pairing="member"``'s paired values and centre, with the scores of
    ``pairing="fold-pooled"``: each kept column's residual against its fold-mates'
    mean, times the pooling factor (measured on the probes, or ``1 / sqrt(F)``)."""

    pooling = "measured"

    def quantity_interval(self, name, estimate, level, spread=None, fold_estimates=None):
        self._check_name(name)
        if not np.isfinite(estimate):
            return math.nan, math.nan
        v = self._paired(name, fold_estimates)
        folds = np.asarray(self.column_folds, dtype=int)[self._kept()]
        errors = self._within_fold_errors(name)
        n_folds = len(set(folds[np.isfinite(v)].tolist()))
        if self.pooling == "measured":
            factor = self._factor(name, errors, n_folds)
        else:
            factor = 1.0 / math.sqrt(max(n_folds, 1))
        finite = np.isfinite(v) & np.isfinite(errors)
        q = finite_sample_quantile(np.where(finite, np.abs(errors) * factor, math.inf), level)
        paired = v[np.isfinite(v)]
        if not (np.isfinite(q) and paired.size):
            return -math.inf, math.inf
        centre = float(np.median(paired))
        return centre - q, centre + q


#: name -> (calibration folds, partitions, pairing, pooling, columns), as
#: ``conformal_draws.CANDIDATES``: one partition into folds.
CANDIDATES = {
    f"{folds} folds, {pairing}{'' if pooling is None else f' ({pooling})'}, {columns}": (
        folds, 1, pairing, pooling, columns)
    for folds in (2, 3)
    for pairing, pooling in (("member", None), ("member-pooled", "measured"),
                             ("member-pooled", "independent"), ("fold-pooled", "measured"),
                             ("fold-pooled", "independent"))
    for columns in ("all", "interior")
}  # fmt: skip


def candidate(cal: ConformalCalibration, pairing: str, pooling, columns: str):
    """One candidate's calibration from the ensemble's (fitted with the probes)."""
    if pairing != "member-pooled":
        return calibration(cal, pairing, pooling, columns)
    out = MemberPooled(**{f.name: getattr(cal, f.name) for f in fields(cal)})
    out = out.with_options(pairing="member", columns=columns)
    out.pooling = pooling
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 selection draws")
    parser.add_argument("--output-dir", default=None)
    add_quiet(parser)
    args = parser.parse_args()
    output_dir = args.output_dir or (
        os.path.join(ROOT, "build", "conformal-member-pooled-quick")
        if args.quick
        else os.path.join(ROOT, "docs", "figures", "calibration")
    )
    os.makedirs(output_dir, exist_ok=True)
    seeds = SELECTION[:2] if args.quick else SELECTION
    start = time.perf_counter()
    bar = progress(args, len(seeds), "draws", unit="draw")
    draws = []
    for seed in seeds:
        draws.append(run_draw(seed, CANDIDATES, candidate))
        bar.update(what=f"selection draw {seed}")
    bar.close()
    table = summary(draws, CANDIDATES)
    out = {
        "command": "python benchmarks/studies/conformal_member_pooled.py"
        + (" --quick" if args.quick else ""),
        "levels": list(LEVELS),
        "selection_seeds": list(seeds),
        "selection": table,
        "draws": draws,
        "run_seconds": time.perf_counter() - start,
    }
    with open(os.path.join(output_dir, "conformal_member_pooled.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    head = ("candidate", "distance", "runout 50/70/90", "stop 50/70/90", "wall 50/70/90",
            "heights 90", "half-width/error")  # fmt: skip
    rows = [
        (name, f"{r['distance']:.3f}",
         *("/".join(f"{r[q][str(lv)]:.2f}" for lv in (0.5, 0.7, 0.9)) for q in QUANTITIES),
         f"{r['heights']['0.9']:.3f}", f"{r['runout_halfwidth_over_error']:.2f}")
        for name, r in sorted(table.items(), key=lambda item: item[1]["distance"])
    ]  # fmt: skip
    print(markdown_table(head, rows))
    print(f"total {out['run_seconds']:.0f} s")


if __name__ == "__main__":
    main()
