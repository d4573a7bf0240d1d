"""Figures of collapses: profiles at chosen times, solved against predicted."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core.physical import PhysicalTrajectory
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import warn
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
        Drawn with one line style each (solid, dashed, dotted, dash-dotted; more
        than four repeat them, with a warning) and one colour per time.  Physical
        trajectories (:meth:`CollapseTrajectory.to_physical`) are drawn in metres
        and labelled in seconds; do not mix them with scaled ones.  A forecast whose
        rollout failed (``on_failure="flag"``) warns, and the legend entries of its
        last profile, where it stopped, end in ", rollout failed".
    times : float or sequence of float, optional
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
    else:
        times = _check_times(times)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5), layout="tight")
    styles = ["-", "--", ":", "-."]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    if len(trajectories) > len(styles):
        warn(
            f"plot_profiles draws {len(trajectories)} trajectories with {len(styles)} line "
            f"styles: trajectories k and k + {len(styles)} are drawn alike; draw at most "
            f"{len(styles)} on one axes."
        )
    for k, traj in enumerate(trajectories):
        status = getattr(traj, "scaled", traj).rollout_status
        if not status.ok:
            warn(
                f"plot_profiles: trajectories[{k}] is a forecast whose rollout failed "
                f"({status.cause}): its last profile, at t = {traj.t[-1]:.3g}{time_unit}, is "
                "where it stopped, not a deposit; its legend says so."
            )
        for j, time in enumerate(times):
            n = int(np.argmin(np.abs(traj.t - time)))
            label = f"t = {traj.t[n]:.3g}{time_unit}"
            if not status.ok and n == traj.t.size - 1:
                label += ", rollout failed"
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


def _units(trajectory) -> tuple[str, str]:
    """The axis units of a trajectory's lengths (and heights) and times."""
    return ("m", "s") if isinstance(trajectory, PhysicalTrajectory) else ("scaled", "scaled")


def _check_times(times) -> list[float]:
    """``times`` as a list of finite numbers (one number is one time), or a ValueError
    naming them: a NaN time would be drawn at the first output, none would draw nothing."""
    raw = np.atleast_1d(np.asarray(times))
    if raw.dtype.kind not in "iuf":  # not "0.5", True or b"1", which float() would take
        raise ValueError(f"times must be numbers, got {times!r}.")
    values = raw.astype(float)
    if values.ndim != 1 or values.size == 0 or not np.isfinite(values).all():
        raise ValueError(f"times must be one or more finite numbers, got {times!r}.")
    return values.tolist()


def plot_spacetime(
    trajectory: CollapseTrajectory | PhysicalTrajectory,
    *,
    ax: Axes | None = None,
    cmap: str = "viridis",
) -> QuadMesh:
    """Space-time map of the height h(x, t) of one trajectory.

    Parameters
    ----------
    trajectory : CollapseTrajectory or PhysicalTrajectory
        The collapse to draw; a physical one in metres and seconds.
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

    if not isinstance(trajectory, (CollapseTrajectory, PhysicalTrajectory)):
        raise TypeError(
            "trajectory must be a CollapseTrajectory or a PhysicalTrajectory, got "
            f"{type(trajectory).__name__}."
        )
    length, time = _units(trajectory)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5), layout="tight")
    mesh = ax.pcolormesh(trajectory.x, trajectory.t, trajectory.h, shading="nearest", cmap=cmap)
    ax.figure.colorbar(mesh, ax=ax, label=f"h ({length})")
    ax.set_xlabel(f"x ({length})")
    ax.set_ylabel(f"t ({time})")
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
        _, ax = plt.subplots(figsize=(5, 3.5), layout="tight")
    ax.loglog(values, errors, "o-", label="RMSE / h0")
    if threshold is not None:
        ax.axhline(threshold, color="grey", ls=":", label=f"RMSE/h0 = {threshold:g}")
    ax.set_xlabel(label)
    ax.set_ylabel("RMSE / h0 (eq. 18)")
    ax.legend(fontsize="small")
    return ax


def animate_collapse(
    trajectories: CollapseTrajectory
    | PhysicalTrajectory
    | Sequence[CollapseTrajectory | PhysicalTrajectory],
    path: str,
    *,
    labels: Sequence[str] | None = None,
    n_frames: int = 60,
    fps: int = 15,
) -> FuncAnimation:
    """Save an animation of one or more collapses as a GIF (matplotlib with pillow).

    Parameters
    ----------
    trajectories : CollapseTrajectory, PhysicalTrajectory or sequence of them
        Drawn together, frame by frame, at the times of the first; physical ones in
        metres and seconds (do not mix them with scaled ones).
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

    if isinstance(trajectories, (CollapseTrajectory, PhysicalTrajectory)):
        trajectories = [trajectories]
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("trajectories must hold at least one trajectory, got none.")
    for k, traj in enumerate(trajectories):
        if not isinstance(traj, (CollapseTrajectory, PhysicalTrajectory)):
            raise TypeError(
                f"trajectories[{k}] must be a CollapseTrajectory or a PhysicalTrajectory, got "
                f"{type(traj).__name__}."
            )
    units = {_units(traj) for traj in trajectories}
    if len(units) > 1:
        raise ValueError(
            "trajectories mixes physical and scaled trajectories; convert them all with "
            "to_physical() or animate them apart."
        )
    [(length, time_unit)] = units
    if not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise ValueError(f"n_frames must be a positive integer, got {n_frames!r}.")
    times = trajectories[0].t
    frames = np.unique(np.linspace(0, times.size - 1, min(n_frames, times.size)).astype(int))
    fig, ax = plt.subplots(figsize=(7, 3.5))  # laid out once below, not at every frame
    lines = []
    for k, traj in enumerate(trajectories):
        label = labels[k] if labels is not None else None
        (line,) = ax.plot(traj.x, traj.h[0], label=label)
        lines.append(line)
    ax.set_ylim(0, 1.05 * max(float(t.h.max()) for t in trajectories))
    ax.set_xlabel(f"x ({length})")
    ax.set_ylabel(f"h ({length})")
    time_unit = " s" if time_unit == "s" else ""
    title = ax.set_title("")
    if labels is not None:
        ax.legend()

    def update(frame):
        time = times[frame]
        for line, traj in zip(lines, trajectories, strict=True):
            line.set_ydata(traj.h[int(np.argmin(np.abs(traj.t - time)))])
        title.set_text(f"t = {time:.3g}{time_unit}")
        return [*lines, title]

    fig.tight_layout()
    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return anim


def _band_label(forecast: EnsembleForecast, level: float) -> str:
    """The legend entry of a band: calibrated on training columns, or the members' spread."""
    if forecast.calibration is not None:
        return f"calibrated {level:.0%} band ({forecast.calibration.n_columns} columns)"
    return f"{level:.0%} band of {forecast.n_members} members"


def _no_band(forecast: EnsembleForecast, level: float, bounded: bool) -> tuple[str, str] | None:
    """Why ``forecast`` has no ``level`` band to draw, in a word for a legend and in full
    for a warning (refused, unbounded, or no member with a value), or None when it has
    one."""
    if forecast.refusal is not None:
        return "refused", forecast.why_unbounded(level)
    if bounded:
        return None
    return "unbounded", f"{level:.0%} unbounded, {forecast.why_unbounded(level)}"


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
        ``lines[1]`` the reference.  A band that is refused or unbounded (``inf``) is
        not drawn: the mean's legend entry says so, and a warning why.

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
        _, ax = plt.subplots(figsize=(7, 3.5), layout="tight")
    n = int(np.argmin(np.abs(forecast.t - time)))
    lower, upper = forecast.band(level)
    label = _band_label(forecast, level)
    missing = _no_band(forecast, level, np.isfinite(upper[n]).all())
    mean_label = "ensemble mean"
    if missing is None:
        ax.fill_between(forecast.x, lower[n], upper[n], alpha=0.35, color="C0", label=label)
    else:  # an unbounded band would fill nothing and its legend entry would lie
        warn(f"plot_band draws no band: {missing[1]}.")
        mean_label += f" (no {level:.0%} band: {missing[0]})"
    ax.plot(forecast.x, forecast.mean[n], color="C0", label=mean_label)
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
        span is the last of them).  A band that is refused, unbounded or without bounds
        (no member has a runout) is not drawn: the title says so, and a warning why.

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

    if not isinstance(forecast, EnsembleForecast):
        raise TypeError(f"forecast must be an EnsembleForecast, got {type(forecast).__name__}.")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5), layout="tight")
    # read as the band reads it: within a cell for a calibration that did (the members'
    # spread, and an older file's calibration, count the front in cells)
    runout = forecast._function("runout_distance")
    runouts = forecast.quantity(runout)
    valued = runouts[np.isfinite(runouts)]
    if valued.size:  # a histogram of NaN alone is an error of numpy's
        ax.hist(valued, bins=max(1, min(10, valued.size)), color="C0", alpha=0.8, label="members")
    lower, upper = forecast.quantity_band("runout_distance", level)
    if np.isnan(lower) or np.isnan(upper):
        missing = ("no member has a runout", "no member has a runout")
    else:
        missing = _no_band(forecast, level, bool(np.isfinite(lower) and np.isfinite(upper)))
    if missing is None:
        ax.axvspan(lower, upper, color="C0", alpha=0.15, label=_band_label(forecast, level))
    else:  # an unbounded span would draw nothing and its legend entry would lie
        warn(f"plot_runout_distribution draws no band: {missing[1]}.")
        ax.set_title(f"no {level:.0%} band: {missing[0]}", fontsize="small")
    if reference is not None:
        ax.axvline(runout(reference), color="k", ls="--", label="reference")
    ax.set_xlabel("runout distance (scaled)")
    ax.set_ylabel("members")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return ax
