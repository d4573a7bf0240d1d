"""Figures of the reproduction (paper Figs. 3-6), drawn without pyplot.

Each figure is a :class:`matplotlib.figure.Figure` saved straight to a file, so
running the experiments never changes the user's matplotlib backend.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.figure import Figure

from skgranular._atomic import atomic_path
from skgranular.experiments.tables import format_value
from skgranular.metrics import rollout_rmse
from skgranular.plotting import plot_rmse

__all__ = ["figure_profiles", "figure_sensitivity"]


def figure_profiles(panels: dict, configs, times, title: str, path) -> None:
    """Solver and data-driven profiles, one row per framework and one panel per
    configuration, at the given times (``None``: the last)."""
    names = list(panels)
    fig = Figure(figsize=(4.2 * len(configs), 3.2 * len(names)))
    axes = fig.subplots(len(names), len(configs), squeeze=False, sharey=True)
    for r, name in enumerate(names):
        truths, preds = panels[name]
        for c, (truth, pred) in enumerate(zip(truths, preds, strict=True)):
            ax = axes[r, c]
            for j, t in enumerate(times):
                colour = f"C{j}"
                tt = pred.t[-1] if t is None else t
                n_p = int(np.argmin(np.abs(pred.t - tt)))
                n_t = int(np.argmin(np.abs(truth.t - tt)))
                ax.plot(
                    truth.x,
                    truth.h[n_t],
                    color=colour,
                    lw=1.5,
                    label=f"solver, t = {truth.t[n_t]:.2f}",
                )
                ax.plot(
                    pred.x,
                    pred.h[n_p],
                    color=colour,
                    ls="--",
                    lw=1.5,
                    label=f"data-driven, t = {pred.t[n_p]:.2f}",
                )
            ok = pred.rollout_status.ok
            rmse = rollout_rmse(truth, pred) if ok else None
            ax.set_title(
                f"{name}, A = {pred.aspect_ratio:g}, RMSE/h0 = {format_value(rmse)}", fontsize=9
            )
            ax.set_xlabel("x")
            ax.set_xlim(0, truth.front_position(1e-3)[-1] * 1.15)  # the thin tail too
        axes[r, 0].set_ylabel("h")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path, overwrite=True) as tmp:  # reproduce checks for old files
        fig.savefig(tmp, dpi=110)


def figure_sensitivity(out: dict, profiles: dict, out_dir) -> None:
    """Figs. 5-6: final profiles and RMSE/h0 against dx / l0 and dt / t_end."""
    for key, label, fname, fig_no in [
        ("dx", "dx / l0", "fig5_dx.png", 5),
        ("dt", "dt / t_end", "fig6_dt.png", 6),
    ]:
        fig = Figure(figsize=(10, 3.6))
        ax_a, ax_b = fig.subplots(1, 2)
        truth = profiles[key][0][2]
        ax_a.plot(truth.x, truth.h[-1], "k", lw=2, label="solver")
        for ratio, pred, _ in profiles[key]:
            label_k = f"{label} = 1/{1 / ratio:.0f}"
            failed = not pred.rollout_status.ok
            if failed:  # the last good profile, at the time the guard stopped it
                label_k += f" (stopped at t = {pred.t[-1]:.2f})"
            ax_a.plot(pred.x, pred.h[-1], ls=":" if failed else "--", label=label_k)
        ax_a.set_xlabel("x")
        ax_a.set_ylabel("h (final)")
        ax_a.legend(fontsize=7)
        ratios = [r[key + ("_over_l0" if key == "dx" else "_over_t_end")] for r in out[key]]
        plot_rmse(ratios, [r["rmse"] for r in out[key]], label=label, ax=ax_b)
        failed_at = [x for x, r in zip(ratios, out[key], strict=True) if r["rmse"] is None]
        if failed_at:
            top = ax_b.get_ylim()[1]
            ax_b.plot(failed_at, [top] * len(failed_at), "rx", label="rollout failed")
            ax_b.legend(fontsize=7)
        framework = out.get("framework", "eulerian")
        fig.suptitle(f"Fig. {fig_no}: sensitivity to {key}, A = 2, {framework}")
        fig.tight_layout()
        with atomic_path(os.path.join(out_dir, fname), overwrite=True) as tmp:
            fig.savefig(tmp, dpi=110)
