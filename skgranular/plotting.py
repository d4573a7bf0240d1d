"""Figures of collapses: profiles at chosen times, solved against predicted."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .trajectory import CollapseTrajectory

__all__ = ["plot_profiles"]


def plot_profiles(
    trajectories: CollapseTrajectory | Sequence[CollapseTrajectory],
    times: Sequence[float] | None = None,
    *,
    labels: Sequence[str] | None = None,
    ax=None,
):
    """Plot height profiles h(x) of one or more trajectories at chosen times.

    Parameters
    ----------
    trajectories : CollapseTrajectory or sequence of them
        Drawn with one line style each (solid, dashed, dotted, ...).
    times : sequence of float, optional
        Times to draw, each at the nearest output time; by default the first
        output, three in between and the last output of the first trajectory.
    labels : sequence of str, optional
        One label per trajectory for the legend.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on; its lines are ordered trajectory by trajectory, time
        by time.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from skgranular import simulate_collapse
    >>> from skgranular.plotting import plot_profiles
    >>> ax = plot_profiles(simulate_collapse(column_width=0.5, dx=0.02), times=[0.0, 1.0])
    >>> len(ax.lines)
    2
    """
    import matplotlib.pyplot as plt

    if isinstance(trajectories, CollapseTrajectory):
        trajectories = [trajectories]
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories must hold at least one trajectory, got none.")
    if labels is not None and len(labels) != len(trajectories):
        raise ValueError(
            f"labels must have one entry per trajectory ({len(trajectories)}), got {len(labels)}."
        )
    if times is None:
        t = trajectories[0].t
        times = list(np.quantile(t, [0.0, 0.25, 0.5, 0.75, 1.0]))
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    styles = ["-", "--", ":", "-."]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, traj in enumerate(trajectories):
        for j, time in enumerate(times):
            n = int(np.argmin(np.abs(traj.t - time)))
            label = f"t = {traj.t[n]:.3g}"
            if labels is not None:
                label = f"{labels[k]}, {label}"
            ax.plot(
                traj.x,
                traj.h[n],
                linestyle=styles[k % len(styles)],
                color=colours[j % len(colours)],
                label=label,
            )
    ax.set_xlabel("x (scaled)")
    ax.set_ylabel("h (scaled)")
    ax.legend(fontsize="small", ncol=2)
    return ax
