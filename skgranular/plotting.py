"""Figures of collapses: profiles at chosen times, solved against predicted."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core.physical import PhysicalTrajectory
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.forecasting.ensemble_forecast import EnsembleForecast

if TYPE_CHECKING:
    from matplotlib.animation import FuncAnimation
    from matplotlib.axes import Axes
    from matplotlib.collections import QuadMesh

__all__ = [
    "animate_collapse",
    "plot_band",
    "plot_profiles",
    "plot_rmse",
    "plot_runout_distribution",
    "plot_spacetime",
]


def plot_profiles(
    trajectories: CollapseTrajectory
    | PhysicalTrajectory
    | Sequence[CollapseTrajectory | PhysicalTrajectory],
    times: Sequence[float] | None = None,
    *,
    labels: Sequence[str] | None = None,
    ax: Axes | None = None,
) -> Axes:
    """Plot height profiles h(x) of one or more trajectories at chosen times.

    Parameters
    ----------
    trajectories : CollapseTrajectory, PhysicalTrajectory or sequence of them
        Drawn with one line style each (solid, dashed, dotted, ...).  Physical
        trajectories (:meth:`CollapseTrajectory.to_physical`) are drawn in metres
        and labelled in seconds; do not mix them with scaled ones.
    times : sequence of float, optional
        Times to draw, each at the nearest output time, in the trajectories' units;
        by default the first output, three in between and the last output of the
        first trajectory.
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
    >>> from skgranular import simulate_collapse
    >>> from skgranular.plotting import plot_profiles
    >>> ax = plot_profiles(simulate_collapse(column_width=0.5, dx=0.02), times=[0.0, 1.0])
    >>> len(ax.lines)
    2
    """
    import matplotlib.pyplot as plt

    if isinstance(trajectories, (CollapseTrajectory, PhysicalTrajectory)):
        trajectories = [trajectories]
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories must hold at least one trajectory, got none.")
    physical = {isinstance(traj, PhysicalTrajectory) for traj in trajectories}
    if len(physical) > 1:
        raise ValueError(
            "trajectories mixes physical and scaled trajectories; convert them all with "
            "to_physical() or draw them on separate axes."
        )
    physical = physical.pop()
    time_unit = " s" if physical else ""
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
            label = f"t = {traj.t[n]:.3g}{time_unit}"
            if labels is not None:
                label = f"{labels[k]}, {label}"
            ax.plot(
                traj.x,
                traj.h[n],
                linestyle=styles[k % len(styles)],
                color=colours[j % len(colours)],
                label=label,
            )
    ax.set_xlabel("x (m)" if physical else "x (scaled)")
    ax.set_ylabel("h (m)" if physical else "h (scaled)")
    ax.legend(fontsize="small", ncol=2)
    return ax


def plot_spacetime(
    trajectory: CollapseTrajectory, *, ax: Axes | None = None, cmap: str = "viridis"
) -> QuadMesh:
    """Space-time map of the height h(x, t) of one trajectory.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        The collapse to draw.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    cmap : str, default="viridis"
        Colour map of h.

    Returns
    -------
    matplotlib.collections.QuadMesh
        The map; its array holds h, and ``mesh.axes`` is the axes.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.plotting import plot_spacetime
    >>> traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
    >>> mesh = plot_spacetime(traj)
    >>> mesh.get_array().shape == traj.h.shape
    True
    """
    import matplotlib.pyplot as plt

    if not isinstance(trajectory, CollapseTrajectory):
        raise TypeError(
            f"trajectory must be a CollapseTrajectory, got {type(trajectory).__name__}."
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    mesh = ax.pcolormesh(trajectory.x, trajectory.t, trajectory.h, shading="nearest", cmap=cmap)
    ax.figure.colorbar(mesh, ax=ax, label="h")
    ax.set_xlabel("x (scaled)")
    ax.set_ylabel("t (scaled)")
    return mesh


def plot_rmse(
    values: Sequence[float],
    rmse: Sequence[float | None],
    *,
    label: str = "parameter",
    ax: Axes | None = None,
    threshold: float | None = 0.01,
) -> Axes:
    """RMSE/h0 against a parameter on logarithmic axes (the paper's Figs. 5b and 6b).

    Parameters
    ----------
    values : sequence of float
        Parameter values, e.g. dx / l0.
    rmse : sequence of float or None
        RMSE/h0 for each value; ``None`` or NaN (a failed rollout) leaves a gap.
    label : str, default="parameter"
        The x-axis label.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    threshold : float or None, default=0.01
        Draw this level as a dotted line (the paper's RMSE/h0 = 0.01).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.

    Examples
    --------
    >>> from skgranular.plotting import plot_rmse
    >>> ax = plot_rmse([0.1, 0.05, 0.02], [0.03, None, 0.008], label="dx / l0")
    >>> ax.lines[0].get_ydata().tolist()[0]
    0.03
    """
    import matplotlib.pyplot as plt

    values = np.asarray(values, dtype=float)
    errors = np.array([np.nan if r is None else r for r in rmse], dtype=float)
    if values.shape != errors.shape:
        raise ValueError(
            f"values and rmse must have the same length, got {values.size} and {errors.size}."
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    ax.loglog(values, errors, "o-", label="RMSE / h0")
    if threshold is not None:
        ax.axhline(threshold, color="grey", ls=":", label=f"RMSE/h0 = {threshold:g}")
    ax.set_xlabel(label)
    ax.set_ylabel("RMSE / h0 (eq. 18)")
    ax.legend(fontsize="small")
    return ax


def animate_collapse(
    trajectories: CollapseTrajectory | Sequence[CollapseTrajectory],
    path: str,
    *,
    labels: Sequence[str] | None = None,
    n_frames: int = 60,
    fps: int = 15,
) -> FuncAnimation:
    """Save an animation of one or more collapses as a GIF (matplotlib with pillow).

    Parameters
    ----------
    trajectories : CollapseTrajectory or sequence of them
        Drawn together, frame by frame, at the times of the first.
    path : str
        Where to write the GIF.
    labels : sequence of str, optional
        One legend label per trajectory.
    n_frames : int, default=60
        Frames, spread evenly over the first trajectory's outputs.
    fps : int, default=15
        Frames per second.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        The animation written.

    Examples
    --------
    >>> import os, tempfile, matplotlib
    >>> matplotlib.use("Agg")
    >>> from skgranular import simulate_collapse
    >>> from skgranular.plotting import animate_collapse
    >>> path = os.path.join(tempfile.mkdtemp(), "collapse.gif")
    >>> anim = animate_collapse(simulate_collapse(column_width=0.5, dx=0.02), path, n_frames=5)
    >>> os.path.getsize(path) > 0
    True
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    if isinstance(trajectories, CollapseTrajectory):
        trajectories = [trajectories]
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories must hold at least one trajectory, got none.")
    if not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise ValueError(f"n_frames must be a positive integer, got {n_frames!r}.")
    times = trajectories[0].t
    frames = np.unique(np.linspace(0, times.size - 1, min(n_frames, times.size)).astype(int))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    lines = []
    for k, traj in enumerate(trajectories):
        label = labels[k] if labels is not None else None
        (line,) = ax.plot(traj.x, traj.h[0], label=label)
        lines.append(line)
    ax.set_ylim(0, 1.05 * max(float(t.h.max()) for t in trajectories))
    ax.set_xlabel("x (scaled)")
    ax.set_ylabel("h (scaled)")
    title = ax.set_title("")
    if labels is not None:
        ax.legend()

    def update(frame):
        time = times[frame]
        for line, traj in zip(lines, trajectories, strict=True):
            line.set_ydata(traj.h[int(np.argmin(np.abs(traj.t - time)))])
        title.set_text(f"t = {time:.3g}")
        return [*lines, title]

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return anim


def _unbounded(forecast: EnsembleForecast, level: float) -> str:
    """Why ``forecast``'s ``level`` band is unbounded, for a legend."""
    cal = forecast.calibration
    if forecast.refusal is not None:
        return "unbounded: refused"
    if cal is not None and level > cal.max_level + 1e-12:
        return f"unbounded: {cal.n_columns} columns calibrate at most {cal.max_level:.0%}"
    return "unbounded"


def plot_band(
    forecast: EnsembleForecast,
    time: float,
    *,
    ax: Axes | None = None,
    reference: CollapseTrajectory | None = None,
    level: float = 0.9,
) -> Axes:
    """A forecast profile of an ensemble with its band, and optionally the reference's.

    Parameters
    ----------
    forecast : EnsembleForecast
        One configuration's forecast by a :class:`~skgranular.CollapseEnsemble`.
    time : float
        Drawn at the nearest output time (of the reference too).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    reference : CollapseTrajectory, optional
        E.g. the solver's solution, drawn as a dashed black line.
    level : float, default=0.9
        Of the band, :meth:`EnsembleForecast.band <skgranular.EnsembleForecast.band>`.

    Returns
    -------
    matplotlib.axes.Axes
        Its ``collections[0]`` is the band, ``lines[0]`` the members' mean and
        ``lines[1]`` the reference.  An unbounded band (refused, or beyond the level its
        columns calibrate) is shaded from the bottom of the axes to their top and its
        label says "unbounded" and why.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EnsembleForecast, simulate_collapse
    >>> from skgranular.plotting import plot_band
    >>> solved = [simulate_collapse(column_width=w, dx=0.02, t_end=1.5, domain_length=3.0)
    ...           for w in (0.48, 0.5, 0.52)]
    >>> ax = plot_band(EnsembleForecast(solved[::2]), 1.0, reference=solved[1])
    >>> len(ax.collections), len(ax.lines)
    (1, 2)
    """
    import matplotlib.pyplot as plt

    if not isinstance(forecast, EnsembleForecast):
        raise TypeError(f"forecast must be an EnsembleForecast, got {type(forecast).__name__}.")
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    n = int(np.argmin(np.abs(forecast.t - time)))
    lower, upper = forecast.band(level)
    label = f"{level:.0%} band of {forecast.n_members} members"
    if np.isfinite(upper[n]).all():
        ax.fill_between(forecast.x, lower[n], upper[n], alpha=0.35, color="C0", label=label)
    else:  # [0, inf): no upper edge to draw; filled to inf it would draw nothing at all
        label += f", {_unbounded(forecast, level)}"
        ax.fill_between(forecast.x, 0, 1, transform=ax.get_xaxis_transform(), alpha=0.35,
                        color="C0", label=label)  # fmt: skip
    ax.plot(forecast.x, forecast.mean[n], color="C0", label="ensemble mean")
    if reference is not None:
        h, _ = reference.at_time(forecast.t[n])
        ax.plot(reference.x, h, "k--", lw=1, label="reference")
    ax.set_title(f"t = {forecast.t[n]:.3g}")
    ax.set_xlabel("x (scaled)")
    ax.set_ylabel("h (scaled)")
    ax.legend(fontsize="small")
    return ax


def plot_runout_distribution(
    forecast: EnsembleForecast,
    *,
    ax: Axes | None = None,
    reference: CollapseTrajectory | None = None,
    level: float = 0.9,
) -> Axes:
    """Histogram of an ensemble forecast's runout distances, with their band, every
    runout read as the band reads it (within a cell for a calibrated forecast).

    Parameters
    ----------
    forecast : EnsembleForecast
        One configuration's forecast by a :class:`~skgranular.CollapseEnsemble`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    reference : CollapseTrajectory, optional
        Its runout is drawn as a dashed black line.
    level : float, default=0.9
        The band, drawn as a shaded span: :meth:`EnsembleForecast.quantity_band
        <skgranular.EnsembleForecast.quantity_band>` of ``"runout_distance"``.

    Returns
    -------
    matplotlib.axes.Axes
        Its ``patches`` are the histogram's bars of the members with a runout (and the
        span is the last of them).  An unbounded side of the band spans to the edge of
        the axes and its label says "unbounded" and why; a band without bounds (NaN: no
        member has a runout) is not drawn and the legend says so.

    Examples
    --------
    >>> from skgranular import EnsembleForecast, simulate_collapse
    >>> from skgranular.plotting import plot_runout_distribution
    >>> solved = [simulate_collapse(column_width=w, dx=0.02, t_end=1.5, domain_length=3.0)
    ...           for w in (0.48, 0.5, 0.52)]
    >>> ax = plot_runout_distribution(EnsembleForecast(solved))
    >>> ax.get_xlabel()
    'runout distance (scaled)'
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    if not isinstance(forecast, EnsembleForecast):
        raise TypeError(f"forecast must be an EnsembleForecast, got {type(forecast).__name__}.")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    # read as the band reads it: within a cell for a calibration that did (the members'
    # spread, and an older file's calibration, count the front in cells)
    runout = forecast._function("runout_distance")
    runouts = forecast.quantity(runout)
    valued = runouts[np.isfinite(runouts)]
    if valued.size:  # an all-NaN histogram is an error of numpy's
        ax.hist(valued, bins=max(1, min(10, valued.size)), color="C0", alpha=0.8, label="members")
    if reference is not None:  # before the span, which may reach the axes' edges
        ax.axvline(runout(reference), color="k", ls="--", label="reference")
    lower, upper = forecast.quantity_band("runout_distance", level)
    label, extra = f"{level:.0%} band", []
    if np.isnan(lower) or np.isnan(upper):
        extra.append(Patch(color="none", label=f"no {label}: no member has a runout"))
    elif np.isfinite(lower) and np.isfinite(upper):
        ax.axvspan(lower, upper, color="C0", alpha=0.15, label=label)
    else:  # an infinite edge would draw nothing: the span reaches the axes' edge instead
        if not ax.has_data():
            ax.set_xlim(0.0, 1.0)
        xlim = ax.get_xlim()
        label += f", {_unbounded(forecast, level)}"
        ax.axvspan(max(lower, xlim[0]), min(upper, xlim[1]), color="C0", alpha=0.15, label=label)
        ax.set_xlim(xlim)
    ax.set_xlabel("runout distance (scaled)")
    ax.set_ylabel("members")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + extra, fontsize="small")
    return ax
