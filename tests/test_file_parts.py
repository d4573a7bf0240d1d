"""Files whose parts must agree (issue 23 B): a trajectory file's width, aspect ratio,
grid and material points, and the column a CSV in metres records."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from skgranular import CollapseTrajectory, PhysicalColumn, load_dem_collapses, simulate_collapse
from skgranular.core.scaling import aspect_ratio_from_width
from skgranular.io import load_profiles, save_profiles

COLUMN = PhysicalColumn(0.2, 0.1, internal_friction_angle=32, basal_friction_angle=24)


@pytest.fixture(scope="module")
def solved():
    return simulate_collapse(column_width=0.3, dx=0.03, output_interval=0.5)


@pytest.fixture(scope="module")
def solved_arrays(solved, tmp_path_factory):
    path = tmp_path_factory.mktemp("parts") / "solved.npz"
    solved.save(path)
    with np.load(path) as data:
        return {k: data[k].copy() for k in data.files}


def edited(tmp_path, arrays, meta_change=None, array_change=None, name="edited.npz"):
    arrays = {k: v.copy() for k, v in arrays.items()}
    meta = json.loads(str(arrays["meta"]))
    if meta_change:
        meta.update(meta_change)
    if array_change:
        array_change(arrays)
    arrays["meta"] = np.array(json.dumps(meta))
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def refused(path, match):
    """Both readers refuse ``path`` with one line naming the file and matching ``match``."""
    for read in (CollapseTrajectory.load, load_profiles):
        with pytest.raises(ValueError, match=match) as info:
            read(path)
        message = str(info.value)
        assert path.name in message and "\n" not in message, message


def domain_of(arrays):
    x = arrays["x"]
    return float(x[-1] + 0.5 * (x[1] - x[0]))


def test_a_column_wider_than_its_domain_is_refused(tmp_path, solved_arrays):
    wide = 1.5 * domain_of(solved_arrays)
    path = edited(tmp_path, solved_arrays, {"column_width": wide, "aspect_ratio": None})
    refused(path, rf"column_width={wide!r} is wider than its domain, which ends at x=")


def test_an_aspect_ratio_that_contradicts_the_width_is_refused(tmp_path, solved, solved_arrays):
    right = solved.aspect_ratio
    path = edited(tmp_path, solved_arrays, {"aspect_ratio": 2.0 * right})
    refused(
        path,
        rf"aspect_ratio={2.0 * right!r} contradicts the aspect ratio {right!r} of "
        r"column_width=0.3 at the friction angles it records \(internal 27.4, basal 22.0",
    )


@pytest.mark.parametrize("shift", [0.3, -0.2, 1.0, 7.0])
def test_a_grid_that_does_not_start_at_the_wall_is_refused(tmp_path, solved_arrays, shift):
    def move(a):
        a["x"] = a["x"] + shift * (a["x"][1] - a["x"][0])

    path = edited(tmp_path, solved_arrays, array_change=move)
    refused(path, r"its grid does not start at the wall: x\[0\]=.*not dx/2=0.015")


@pytest.mark.parametrize(
    "name, index, where",
    [("material_x", (3, 2), "end"), ("material_x", (0, 0), "wall"), ("material_x0", (4,), "end")],
)
def test_material_points_outside_the_domain_are_refused(
    tmp_path, solved_arrays, name, index, where
):
    value = domain_of(solved_arrays) + 0.1 if where == "end" else -0.01

    def move(a):
        a[name][index] = value

    path = edited(tmp_path, solved_arrays, array_change=move)
    shown = ", ".join(map(str, index))
    refused(path, rf"{name}\[{shown}\]={value!r} lies outside its domain \[0, ")


@given(
    offset=st.floats(-0.49, 2.0).filter(lambda v: abs(v) > 1e-5),
    where=st.integers(0, 10_000),
)
def test_any_misplaced_part_is_refused_and_a_faithful_file_loads(
    tmp_path, solved_arrays, offset, where
):
    """Hypothesis: a grid moved off the wall by any part of a cell, a column or a material
    point beyond the domain's end by any amount, are refused; the file as written loads."""
    a = solved_arrays
    dx = float(a["x"][1] - a["x"][0])
    domain = domain_of(a)
    path = edited(tmp_path, a, name="faithful.npz")
    back = CollapseTrajectory.load(path)
    np.testing.assert_array_equal(back.material_x, a["material_x"])

    def shift(b):
        b["x"] = b["x"] + offset * dx

    with pytest.raises(ValueError, match="does not start at the wall"):
        CollapseTrajectory.load(edited(tmp_path, a, array_change=shift))
    beyond = domain * (1 + abs(offset))
    with pytest.raises(ValueError, match="is wider than its domain"):
        CollapseTrajectory.load(edited(tmp_path, a, {"column_width": beyond, "aspect_ratio": None}))
    flat = where % a["material_x"].size

    def move(b):
        b["material_x"].ravel()[flat] = beyond

    with pytest.raises(ValueError, match=r"material_x\[\d+, \d+\]=.* lies outside"):
        CollapseTrajectory.load(edited(tmp_path, a, array_change=move))


def test_a_column_as_wide_as_the_domain_loads(tmp_path, solved_arrays):
    """The neighbour of the refused case: a column filling its domain exactly."""
    domain = domain_of(solved_arrays)
    path = edited(tmp_path, solved_arrays, {"column_width": domain, "aspect_ratio": None})
    assert CollapseTrajectory.load(path).column_width == domain


def test_an_aspect_ratio_against_the_physical_column_it_records(tmp_path):
    traj = simulate_collapse(column=COLUMN, dx=0.03, output_interval=0.5)
    path = tmp_path / "column.npz"
    traj.save(path)
    assert CollapseTrajectory.load(path).aspect_ratio == pytest.approx(2.0, rel=1e-12)
    with np.load(path) as data:
        arrays = {k: data[k].copy() for k in data.files}
    refused(
        edited(tmp_path, arrays, {"aspect_ratio": 1.0}),
        r"aspect_ratio=1.0 contradicts the aspect ratio 2.0 of the physical column it records",
    )


def test_a_dem_column_with_a_wrong_aspect_ratio_is_refused(tmp_path):
    traj = load_dem_collapses([1.0])[0]
    path = tmp_path / "dem.npz"
    traj.save(path)
    assert CollapseTrajectory.load(path).aspect_ratio == traj.aspect_ratio
    with np.load(path) as data:
        arrays = {k: data[k].copy() for k in data.files}
    refused(edited(tmp_path, arrays, {"aspect_ratio": 1.2}), "aspect_ratio=1.2 contradicts")


def test_a_file_that_records_no_angles_keeps_its_own_aspect_ratio(tmp_path):
    """Nothing to contradict: a hand-made trajectory with no angles, column or solver."""
    x = (np.arange(10) + 0.5) * 0.1
    h = np.where(x < 0.5, 1.0, 0.0)[None].repeat(2, 0)
    traj = CollapseTrajectory(t=[0, 1], x=x, h=h, u=0 * h, column_width=0.5, aspect_ratio=3.0)
    path = tmp_path / "hand.npz"
    traj.save(path)
    assert CollapseTrajectory.load(path).aspect_ratio == 3.0
    assert aspect_ratio_from_width(0.5) != pytest.approx(3.0)


# -- the column a CSV in metres records -----------------------------------------------------


@pytest.fixture(scope="module")
def metres_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("metres") / "metres.csv"
    traj = simulate_collapse(column=COLUMN, dx=0.03, output_interval=0.5)
    save_profiles(traj, path, units="physical")
    return path


READ = {"h0": 0.2, "internal_friction_angle": 32, "basal_friction_angle": 24}
GOOD = (
    '{"height": 0.2, "width": 0.1, "internal_friction_angle": 32.0, '
    '"basal_friction_angle": 24.0, "g": 9.81}'
)


@pytest.mark.parametrize(
    "record, match",
    [
        (None, r"records no column \('; column \{...\}'\)"),
        ('{"height": 0.2, "width": }', r"is not valid JSON"),
        ('{"height": 0.2}', r"is not a column: physical column record .* lacks \['width'\]"),
        ('{"height": 0.2, "width": "0.1"}', r"width must be a real number, got str"),
        ('{"height": 0.2, "width": true}', r"is not a column: width must be a real number"),
        ('{"height": 0.2, "width": -0.1}', r"is not a column: width must be a positive"),
        ('{"height": 0.2, "width": 0.1, "colour": 1}', r"unknown keys \['colour'\]"),
    ],
)
def test_a_csv_in_metres_with_an_unreadable_column_record_is_refused(
    tmp_path, metres_csv, record, match
):
    """It fell back to a width guessed from the first profile; now it is an error."""
    text = metres_csv.read_text()
    assert GOOD in text
    line = f"; column {GOOD}"
    text = text.replace(line, "" if record is None else f"; column {record}")
    path = tmp_path / "edited.csv"
    path.write_text(text)
    for kwargs in (READ, {}):  # with or without h0: the record is checked first
        with pytest.raises(ValueError, match=match) as info:
            load_profiles(path, **kwargs)
        assert "edited.csv" in str(info.value) and "\n" not in str(info.value)


def test_a_csv_in_metres_with_its_record_intact_still_reads_its_width(metres_csv):
    back = load_profiles(metres_csv, **READ)
    assert back.column_width == pytest.approx(COLUMN.column_width, rel=1e-12)
    assert back.aspect_ratio == pytest.approx(2.0, rel=1e-12)
