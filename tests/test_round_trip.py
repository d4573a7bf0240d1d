"""Every writer/reader pair gives back what it was given (issue 23 C): the column's width
and aspect ratio, every cell (a wet last one too), the times, heights and velocities."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from skgranular import CollapseTrajectory, PhysicalColumn, simulate_collapse
from skgranular.io import load_profiles, save_profiles

COLUMN = PhysicalColumn(0.2, 0.1, internal_friction_angle=32, basal_friction_angle=24, g=1.62)
READ = {"h0": 0.2, "internal_friction_angle": 32, "basal_friction_angle": 24, "g": 1.62}


def synthetic(seed, n_cells, n_times, dx, fill, aspect_ratio, wet_last=True):
    """Random non-negative profiles on cells of ``dx`` from the wall, a column filling
    ``fill`` of the domain; the last cell wet at every time (or not)."""
    rng = np.random.default_rng(seed)
    x = (np.arange(n_cells) + 0.5) * dx
    h = rng.uniform(0.0, 2.0, size=(n_times, n_cells)) * (
        rng.uniform(size=(n_times, n_cells)) > 0.3
    )
    h[:, -1] = rng.uniform(0.1, 1.0, size=n_times) if wet_last else 0.0
    u = rng.normal(size=(n_times, n_cells))
    t = np.cumsum(rng.uniform(0.01, 0.5, size=n_times)) - 0.01
    width = fill * n_cells * dx
    return CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=width, aspect_ratio=aspect_ratio)


def assert_same(back, traj, *, material=False):
    assert back.column_width == traj.column_width
    assert back.aspect_ratio == traj.aspect_ratio
    for name in ("t", "x", "h", "u") + (
        ("material_x0", "material_x", "material_h", "material_u") if material else ()
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name), err_msg=name)


WRITERS = {
    "csv": lambda traj, path: save_profiles(traj, path.with_suffix(".csv"), overwrite=True),
    "npz": lambda traj, path: save_profiles(traj, path.with_suffix(".npz"), overwrite=True),
    "save": lambda traj, path: traj.save(path.with_suffix(".npz"), overwrite=True),
}
READERS = {
    "csv": [load_profiles],
    "npz": [load_profiles, CollapseTrajectory.load],
    "save": [load_profiles, CollapseTrajectory.load],
}
SUFFIX = {"csv": ".csv", "npz": ".npz", "save": ".npz"}


@pytest.mark.parametrize("writer", sorted(WRITERS))
@given(
    seed=st.integers(0, 2**32 - 1),
    n_cells=st.integers(2, 40),
    n_times=st.integers(2, 6),
    dx=st.one_of(st.sampled_from([0.01, 0.02, 0.1, 1 / 3]), st.floats(1e-3, 10.0)),
    fill=st.floats(0.05, 1.0),
    aspect_ratio=st.one_of(st.none(), st.floats(0.1, 20.0)),
)
def test_every_writer_and_reader_round_trip_exactly(
    tmp_path, writer, seed, n_cells, n_times, dx, fill, aspect_ratio
):
    traj = synthetic(seed, n_cells, n_times, dx, fill, aspect_ratio)
    path = tmp_path / "rt"
    WRITERS[writer](traj, path)
    for read in READERS[writer]:
        assert_same(read(path.with_suffix(SUFFIX[writer])), traj)


@pytest.mark.parametrize(
    "make",
    [
        lambda: simulate_collapse(aspect_ratio=1.0, dx=0.01, output_interval=0.5),  # issue 23
        lambda: simulate_collapse(column_width=0.3, dx=0.02, output_interval=0.25),
        lambda: synthetic(1, 12, 3, 0.1, 1.0, 2.0),  # the column fills the domain, wet to its end
        lambda: synthetic(2, 25, 4, 0.04, 0.5, None, wet_last=False),
    ],
)
def test_a_scaled_csv_round_trips_solved_and_edge_trajectories(tmp_path, make):
    traj = make()
    path = tmp_path / "rt.csv"
    save_profiles(traj, path)
    back = load_profiles(path)
    assert_same(back, traj)
    assert back.x.size == traj.x.size and back.settings["dx"] == pytest.approx(traj.dx)
    back = load_profiles(path, dx=traj.dx, column_width=traj.column_width)  # the file's own
    assert_same(back, traj)


def test_an_npz_round_trips_the_material_points_too(tmp_path):
    traj = simulate_collapse(column_width=0.3, dx=0.02, output_interval=0.25)
    save_profiles(traj, tmp_path / "rt.npz")
    assert_same(load_profiles(tmp_path / "rt.npz"), traj, material=True)


def filled_column():
    """The column on 7 cells that it fills exactly: wet to the last cell."""
    traj = synthetic(4, 7, 3, COLUMN.column_width / 7, 1.0, COLUMN.aspect_ratio)
    traj.column_width = COLUMN.column_width
    traj.settings["physical_column"] = COLUMN.to_dict()
    return traj


@pytest.mark.parametrize(
    "make",
    [lambda: simulate_collapse(column=COLUMN, dx=0.02, output_interval=0.25), filled_column],
)
def test_a_csv_in_metres_round_trips_to_round_off(tmp_path, make):
    """Through seconds and metres: the column, the aspect ratio and every position exactly,
    the times, heights and velocities to the round-off of the scales."""
    traj = make()
    path = tmp_path / "metres.csv"
    save_profiles(traj, path, units="physical")
    back = load_profiles(path, **READ)
    assert back.column_width == traj.column_width and back.aspect_ratio == traj.aspect_ratio
    np.testing.assert_array_equal(back.x, traj.x)
    for name in ("t", "h", "u"):
        np.testing.assert_allclose(getattr(back, name), getattr(traj, name), rtol=1e-13, atol=1e-15)
    assert back.to_physical().column == COLUMN


def old_style(path, new_path, *records):
    """The file as skgranular wrote it before it recorded ``records`` on its second line."""
    lines = path.read_text().splitlines(keepends=True)
    for record in records:
        start = lines[1].index(f"; {record} {{")
        end = lines[1].index("}", start) + 1
        lines[1] = lines[1][:start] + lines[1][end:]
    lines[1] = lines[1].replace("; t, x, h, u in the model's scaled units", "")
    new_path.write_text("".join(lines))
    return new_path


def test_older_csvs_without_the_records_still_load(tmp_path):
    traj = simulate_collapse(aspect_ratio=1.0, dx=0.01, output_interval=0.5)
    save_profiles(traj, tmp_path / "new.csv")
    old = old_style(tmp_path / "new.csv", tmp_path / "old.csv", "scaled column", "grid")
    assert "column" not in old.read_text().splitlines()[1]
    back = load_profiles(old)
    # as before: the grid ends at the last sample and the width is the wet extent
    assert back.x.size == traj.x.size - 1
    np.testing.assert_allclose(back.h, traj.h[:, :-1], atol=1e-12)
    metres = simulate_collapse(column=COLUMN, dx=0.02, output_interval=0.25)
    save_profiles(metres, tmp_path / "new_m.csv", units="physical")
    old_m = old_style(tmp_path / "new_m.csv", tmp_path / "old_m.csv", "grid")
    back = load_profiles(old_m, **READ)
    assert back.column_width == metres.column_width
    np.testing.assert_allclose(back.h, metres.h[:, : back.x.size], atol=1e-12)


@pytest.fixture(scope="module")
def scaled_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("scaled") / "scaled.csv"
    save_profiles(synthetic(3, 6, 2, 0.1, 0.5, 1.5), path)
    return path


@pytest.mark.parametrize(
    "old, new, match",
    [
        ('"n_cells": 6', '"n_cells": true', r"gives n_cells=True, not a positive integer"),
        ('"n_cells": 6', '"n_cells": 6.0', r"gives n_cells=6.0, not a positive integer"),
        ('"n_cells": 6', '"n_cells": 7', r"has 6 samples at x = 0.05 to 0.55.*, not one at each"),
        ('"dx": 0.1', '"dx": 0.2', r"not one at each centre of the 6 cells of dx=0.2"),
        ('"dx": 0.1', '"dx": -0.1', r"gives dx=-0.1, not a positive finite number"),
        ('"aspect_ratio": 1.5', '"aspect_ratio": "1.5"', r"aspect_ratio='1.5', not a positive"),
        ('"column_width": 0.30000000000000004', '"column_width": 0', r"column_width=0, not"),
        ('"column_width": 0.30000000000000004', '"column_width": 0.9', r"column_width its second"),
        ('; grid {"dx": 0.1, "n_cells": 6}', "", r"records no grid \('; grid \{...\}'\)"),
        ("; scaled column {", "; scaled column {x", r"column its second .* is not valid JSON"),
        ("; scaled column {", "; scaled kolumn {", r"records no column \('; scaled column"),
        ('{"dx": 0.1, ', '{"dx": 0.1, "dy": 1, ', r"must have the keys \['dx', 'n_cells'\]"),
    ],
)
def test_a_scaled_csv_whose_records_are_unreadable_or_disagree_is_refused(
    tmp_path, scaled_csv, old, new, match
):
    text = scaled_csv.read_text()
    assert old in text.splitlines()[1], text.splitlines()[1]
    path = tmp_path / "edited.csv"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ValueError, match=match) as info:
        load_profiles(path)
    assert "edited.csv" in str(info.value) and "\n" not in str(info.value)


def test_a_scaled_csv_is_read_without_h0(scaled_csv):
    with pytest.raises(ValueError, match=r"h0=0.1 is for dimensional profiles.*without h0"):
        load_profiles(scaled_csv, h0=0.1)


def test_a_grid_other_than_the_recorded_one_is_interpolated(scaled_csv):
    """The caller's own dx still resamples, as for any CSV."""
    traj = synthetic(3, 6, 2, 0.1, 0.5, 1.5)
    # its grid ends at x = 0.45, and the wet samples at 0.5 and 0.55 are left out: said
    with pytest.warns(UserWarning, match=r"grid ends at x=0.45.* 2 of 2 profiles.*leaves out"):
        back = load_profiles(scaled_csv, dx=0.15)
    assert back.dx == pytest.approx(0.15) and back.x.size == 3
    centres = (np.arange(back.x.size) + 0.5) * 0.15
    expected = np.stack([np.interp(centres, traj.x, h, right=0.0) for h in traj.h])
    np.testing.assert_allclose(back.h, expected, rtol=1e-12)


@pytest.mark.parametrize("which", ["first", "middle", "last", "none"])
def test_a_scaled_csv_keeps_the_time_of_rest(tmp_path, which):
    traj = synthetic(3, 12, 9, 0.1, 0.4, 1.0)
    traj.t_rest = {"first": traj.t[0], "middle": traj.t[4], "last": traj.t[-1], "none": None}[which]
    save_profiles(traj, tmp_path / "r.csv")
    assert load_profiles(tmp_path / "r.csv").t_rest == traj.t_rest


def test_a_csv_at_rest_from_the_release_keeps_t_rest_zero(tmp_path):
    traj = synthetic(4, 10, 5, 0.1, 0.5, 1.0)
    traj.t = traj.t - traj.t[0]
    traj.t_rest = 0.0
    save_profiles(traj, tmp_path / "r.csv")
    assert load_profiles(tmp_path / "r.csv").t_rest == 0.0


def test_a_physical_csv_keeps_the_time_of_rest_as_its_times(tmp_path):
    traj = simulate_collapse(column=COLUMN, dx=0.02)
    assert traj.t_rest is not None
    save_profiles(traj, tmp_path / "r.csv", units="physical")
    back = load_profiles(tmp_path / "r.csv", **READ)
    # seconds and back: the same round-off as the stored times themselves
    k = int(np.argmin(np.abs(traj.t - traj.t_rest)))
    assert abs(back.t_rest - traj.t_rest) <= 4 * max(abs(back.t[k] - traj.t[k]), 1e-15)


@pytest.mark.parametrize("record", ['{"t_rest": "soon"}', '{"t_rest": -1}', '{"when": 1}', "{"])
def test_a_damaged_time_of_rest_is_refused_naming_the_file(tmp_path, record):
    traj = synthetic(5, 10, 5, 0.1, 0.5, 1.0)
    traj.t_rest = float(traj.t[2])
    path = tmp_path / "r.csv"
    save_profiles(traj, path)
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = lines[1].replace(f'rest {{"t_rest": {traj.t_rest!r}}}', f"rest {record}")
    assert "rest " + record in lines[1]
    path.write_text("".join(lines))
    with pytest.raises(ValueError, match=r"r\.csv.*time of rest"):
        load_profiles(path)
