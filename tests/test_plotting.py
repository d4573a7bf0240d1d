"""Plots draw what they say: checked on the Agg backend by their lines and data."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from skgranular.plotting import (  # noqa: E402
    animate_collapse,
    plot_profiles,
    plot_rmse,
    plot_spacetime,
)


def test_profiles_draw_each_trajectory_at_each_time(small_collapses):
    a, b = small_collapses
    ax = plot_profiles([a, b], times=[0.0, 0.5, 1.0], labels=["solver", "other"])
    assert len(ax.lines) == 6
    n = int(np.argmin(np.abs(b.t - 0.5)))
    np.testing.assert_array_equal(ax.lines[4].get_xdata(), b.x)
    np.testing.assert_array_equal(ax.lines[4].get_ydata(), b.h[n])
    assert ax.lines[4].get_label() == f"other, t = {b.t[n]:.3g}"
    assert ax.lines[0].get_linestyle() == "-" and ax.lines[3].get_linestyle() == "--"
    assert ax.get_xlabel() == "x (scaled)" and ax.get_ylabel() == "h (scaled)"
    plt.close("all")


def test_profiles_reject_mismatched_labels(small_collapses):
    with pytest.raises(ValueError, match="one entry per trajectory"):
        plot_profiles(small_collapses, labels=["only one"])


def test_spacetime_map_holds_the_heights(small_collapses):
    traj = small_collapses[0]
    mesh = plot_spacetime(traj)
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(traj.h.shape), traj.h)
    assert mesh.axes.get_ylabel() == "t (scaled)"
    plt.close("all")


def test_rmse_plot_leaves_gaps_for_failures():
    ax = plot_rmse([1 / 10, 1 / 20, 1 / 50], [0.04, None, 0.009], label="dx / l0")
    y = ax.lines[0].get_ydata()
    assert y[0] == 0.04 and np.isnan(y[1]) and y[2] == 0.009
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.lines[1].get_ydata()[0] == 0.01  # the paper's threshold
    assert ax.get_xlabel() == "dx / l0"
    plt.close("all")


def test_animation_writes_a_gif_with_the_frames(small_collapses, tmp_path):
    path = tmp_path / "c.gif"
    animate_collapse(small_collapses[0], str(path), n_frames=4)
    with Image.open(path) as img:
        assert img.format == "GIF"
        assert img.n_frames == 4


def _three_members(refusal=None):
    from skgranular import EnsembleForecast, simulate_collapse

    solved = [
        simulate_collapse(column_width=w, dx=0.04, t_end=1.0, domain_length=2.5)
        for w in (0.48, 0.5, 0.52)
    ]
    return EnsembleForecast(solved, refusal=refusal)


def test_a_refused_band_is_not_drawn_and_the_legend_says_so():
    from skgranular.plotting import plot_band, plot_runout_distribution

    forecast = _three_members(refusal="the column lies outside the training range")
    with pytest.warns(
        UserWarning, match=r"plot_band draws no band: refused: the column lies outside"
    ):
        ax = plot_band(forecast, 0.5)
    assert not ax.collections  # no band of [0, inf) posing as the members' spread
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["ensemble mean (no 90% band: refused)"]
    with pytest.warns(UserWarning, match="plot_runout_distribution draws no band: refused"):
        ax = plot_runout_distribution(forecast)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["members"] and ax.get_title() == "no 90% band: refused"
    plt.close("all")


def test_a_bounded_band_keeps_its_legend_entry():
    from skgranular.plotting import plot_band, plot_runout_distribution

    forecast = _three_members()
    ax = plot_band(forecast, 0.5, level=0.8)
    assert len(ax.collections) == 1 and ax.collections[0].get_label() == "80% band of 3 members"
    ax = plot_runout_distribution(forecast)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "members",
        "90% band of 3 members",
    ]
    plt.close("all")


def test_profiles_take_one_time_and_refuse_nan_or_no_times(small_collapses):
    traj = small_collapses[0]
    ax = plot_profiles(traj, times=0.5)  # one number: one time
    n = int(np.argmin(np.abs(traj.t - 0.5)))
    assert len(ax.lines) == 1 and ax.lines[0].get_label() == f"t = {traj.t[n]:.3g}"
    for bad in ([np.nan], [], [[0.1, 0.2]], ["soon"], "0.5", True, [True], b"1"):
        with pytest.raises(ValueError, match="times must be"):
            plot_profiles(traj, times=bad)
    plt.close("all")


def test_profiles_warn_when_trajectories_would_be_drawn_alike(small_collapses):
    a, b = small_collapses
    with pytest.warns(UserWarning, match="5 trajectories with 4 line styles"):
        ax = plot_profiles([a, b, a, b, b], times=[0.0])
    assert ax.lines[0].get_linestyle() == ax.lines[4].get_linestyle()
    plt.close("all")


def test_profiles_of_a_failed_forecast_say_where_it_stopped(small_collapses):
    from dataclasses import replace

    from skgranular.core.base import RolloutStatus

    traj = small_collapses[0]
    cut = 20
    failed = replace(
        traj,
        t=traj.t[:cut],
        h=traj.h[:cut],
        u=traj.u[:cut],
        material_x=None,
        material_h=None,
        material_u=None,
        t_rest=None,
        settings={**traj.settings, **RolloutStatus("non-finite values", 21).to_settings()},
    )
    assert not failed.rollout_status.ok
    with pytest.warns(UserWarning, match=r"trajectories\[1\] .* failed \(non-finite values\)"):
        ax = plot_profiles([traj, failed], times=[0.0, 5.0], labels=["solver", "forecast"])
    labels = [line.get_label() for line in ax.lines]
    assert labels[1] == f"solver, t = {traj.t[-1]:.3g}"  # a solved trajectory: no note
    assert labels[2] == "forecast, t = 0"
    assert labels[3] == f"forecast, t = {failed.t[-1]:.3g}, rollout failed"
    plt.close("all")


def _physical(dx=0.02):
    from skgranular import PhysicalColumn, simulate_collapse

    return simulate_collapse(column=PhysicalColumn(0.2, 0.1), dx=dx).to_physical()


def test_spacetime_map_of_a_physical_trajectory_is_in_metres_and_seconds():
    traj = _physical()
    mesh = plot_spacetime(traj)
    assert (mesh.axes.get_xlabel(), mesh.axes.get_ylabel()) == ("x (m)", "t (s)")
    assert mesh.colorbar.ax.get_ylabel() == "h (m)"
    np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(traj.h.shape), traj.h)
    assert plot_spacetime(traj.to_scaled()).colorbar.ax.get_ylabel() == "h (scaled)"
    plt.close("all")
    with pytest.raises(TypeError, match="CollapseTrajectory or a PhysicalTrajectory, got list"):
        plot_spacetime([traj])


def test_animation_of_a_physical_trajectory_is_in_metres_and_seconds(tmp_path):
    traj = _physical()
    anim = animate_collapse(traj, str(tmp_path / "p.gif"), n_frames=3)
    ax = anim._fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "h (m)")
    assert ax.get_title().endswith(" s") and ax.get_ylim()[1] == pytest.approx(1.05 * 0.2)
    with pytest.raises(ValueError, match="mixes physical and scaled"):
        animate_collapse([traj, traj.to_scaled()], str(tmp_path / "q.gif"))


def test_the_default_figures_hold_their_axis_labels(small_collapses):
    """A figure a plot function makes keeps its labels inside it when saved as it is (the
    x label of the 7 x 3.5 inch figures was cut off at the bottom)."""
    traj = small_collapses[0]
    for ax in (plot_profiles(traj), plot_spacetime(traj).axes, plot_rmse([0.5], [0.01])):
        fig = ax.figure
        fig.canvas.draw()
        inside = fig.bbox
        for label in (ax.xaxis.label, ax.yaxis.label):
            box = label.get_window_extent()
            assert box.y0 >= inside.y0 and box.x0 >= inside.x0, label.get_text()
    plt.close("all")
