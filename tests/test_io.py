"""Bringing your own data: loaders against files of known content."""

import math
import re
import warnings

import numpy as np
import pytest
from skgranular.scaling import earth_pressure_coefficient

from skgranular import EulerianStencilTransformer, simulate_collapse
from skgranular.io import load_profiles, scale_to_model


def write_csv(path, traj, with_u=True, stride=1):
    with open(path, "w") as fh:
        fh.write("t,x,h" + (",u" if with_u else "") + "\n")
        for n in range(traj.n_times):
            for i in range(0, traj.x.size, stride):
                row = [traj.t[n], traj.x[i], traj.h[n, i]] + ([traj.u[n, i]] if with_u else [])
                fh.write(",".join(repr(float(v)) for v in row) + "\n")


def test_csv_round_trip_recovers_the_profiles(tmp_path, small_collapses):
    traj = small_collapses[0]
    sub = slice(0, 30)
    path = tmp_path / "p.csv"
    short = type(traj)(t=traj.t[sub], x=traj.x, h=traj.h[sub], u=traj.u[sub], column_width=0.3)
    write_csv(path, short)
    back = load_profiles(path, dx=traj.dx)
    np.testing.assert_allclose(back.t, short.t)
    np.testing.assert_allclose(back.x, short.x[: back.x.size])
    np.testing.assert_allclose(back.h, short.h[:, : back.x.size], atol=1e-12)
    np.testing.assert_allclose(back.u, short.u[:, : back.x.size], atol=1e-12)
    assert back.settings["velocity"] == "measured"
    assert back.column_width == pytest.approx(0.3, abs=traj.dx)


def test_npz_of_plain_arrays_and_estimated_velocity(tmp_path):
    """Without u the loader estimates it from mass conservation; on the solver's own
    collapse that estimate follows the solver's velocity."""
    traj = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.01)
    path = tmp_path / "p.npz"
    np.savez(path, t=traj.t, x=traj.x, h=traj.h)
    back = load_profiles(path)
    assert back.settings["velocity"] == "estimated from mass conservation"
    np.testing.assert_allclose(back.h, traj.h[:, : back.x.size], atol=1e-9)
    inner = (traj.h[:, : back.x.size] > 0.05) & (traj.t[:, None] > 0.1) & (traj.t[:, None] < 1.5)
    err = np.abs(back.u - traj.u[:, : back.x.size])[inner]
    assert np.median(err) < 0.02
    # and the frameworks learn from it
    X, y, _ = EulerianStencilTransformer(dx=0.02, dt=0.02).collect(back)
    assert X.shape[0] > 1000 and np.all(np.isfinite(y))


def test_npz_array_names_are_read_in_any_case_as_a_csv_header(tmp_path):
    # a measured "U" was left out in silence, and the velocity estimated instead
    x = (np.arange(4) + 0.5) * 0.1
    h = np.array([[1.0, 1.0, 0, 0], [0.8, 0.6, 0.4, 0]])
    u = np.array([[0.0, 0, 0, 0], [0.1, 0.2, 0.3, 0]])
    np.savez(tmp_path / "p.npz", T=[0.0, 0.1], X=x, H=h, U=u)
    back = load_profiles(tmp_path / "p.npz")
    assert back.settings["velocity"] == "measured"
    np.testing.assert_allclose(back.u[1], [0.1, 0.2, 0.3], rtol=1e-9)
    np.savez(tmp_path / "both.npz", t=[0.0, 0.1], x=x, h=h, u=u, U=u)
    with pytest.raises(ValueError, match=r"both.npz' holds both arrays 'u' and 'U'"):
        load_profiles(tmp_path / "both.npz")


def test_trajectory_files_load_as_they_are(tmp_path, small_collapses):
    path = tmp_path / "t.npz"
    small_collapses[1].save(path)
    back = load_profiles(path)
    np.testing.assert_array_equal(back.h, small_collapses[1].h)


def test_dimensional_data_are_scaled_by_eq3(tmp_path):
    h0, g = 0.2, 9.81
    k = earth_pressure_coefficient()
    tan_d = math.tan(math.radians(22.0))
    out = scale_to_model(t=[1.0], x=[1.0], h=[0.1], u=[1.0], h0=h0)
    assert out["x"][0] == pytest.approx(tan_d / (h0 * k))
    assert out["t"][0] == pytest.approx(tan_d * math.sqrt(g / (h0 * k)))
    assert out["h"][0] == pytest.approx(0.5)
    assert out["u"][0] == pytest.approx(1 / math.sqrt(g * h0 * k))
    # a dimensional file: column 0.1 m wide, 0.2 m tall, sampled every 5 mm
    x_hat = np.arange(0.0025, 0.5, 0.005)
    t_hat = np.array([0.0, 0.05])
    h_hat = np.stack([np.where(x_hat < 0.1, 0.2, 0.0), np.where(x_hat < 0.12, 0.15, 0.0)])
    path = tmp_path / "lab.npz"
    np.savez(path, t=t_hat, x=x_hat, h=h_hat)
    traj = load_profiles(path, h0=h0, column_width=0.1)
    assert traj.h.max() == pytest.approx(1.0)
    assert traj.column_width == pytest.approx(0.1 * tan_d / (h0 * k))
    assert traj.t[1] == pytest.approx(0.05 * tan_d * math.sqrt(g / (h0 * k)))


@pytest.mark.parametrize(("h0", "times"), [(20.0, "0.01"), (0.0002, "1e[+]03"), (0.2, None)])
def test_an_h0_in_other_units_than_the_file_is_warned_of(tmp_path, h0, times):
    # a file in metres read with h0 in centimetres (or millimetres data with h0 in metres)
    # was scaled in silence: the model then learned columns 0.01 (or 1000) h0 tall
    import warnings

    x_hat = np.arange(0.0025, 0.5, 0.005)
    h_hat = np.stack([np.where(x_hat < 0.1, 0.2, 0.0), np.where(x_hat < 0.12, 0.15, 0.0)])
    path = tmp_path / "lab.npz"
    np.savez(path, t=np.array([0.0, 0.05]), x=x_hat, h=h_hat)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = load_profiles(path, h0=h0, column_width=0.1)
    messages = [str(w.message) for w in caught]
    assert traj.h[0].max() == pytest.approx(0.2 / h0)  # scaled as given, whatever it says
    if times is None:
        assert messages == []
    else:
        [message] = messages
        assert re.search(rf"lab\.npz.*tallest height is 0\.2, {times} times h0={h0!r}", message)


@pytest.mark.parametrize("h0", [0.0, -0.1, float("nan"), float("inf")])
@pytest.mark.parametrize("units", ["physical", "scaled"])
def test_an_h0_that_is_no_height_is_named_as_such_whatever_the_file(tmp_path, h0, units):
    # a CSV that records its units said "h0=0.0 differs from the h0=0.1 of the column"
    # (or "h0=-0.1 is for dimensional profiles"), as if h0=0 were a height
    from skgranular import PhysicalColumn
    from skgranular.io import save_profiles

    run = simulate_collapse(column=PhysicalColumn(0.1, 0.1, 34, 26), dx=0.05)
    save_profiles(run, tmp_path / "p.csv", units=units)
    angles = {"internal_friction_angle": 34, "basal_friction_angle": 26}
    with pytest.raises(ValueError, match=rf"^h0 must be a positive finite height, got {h0!r}\.$"):
        load_profiles(tmp_path / "p.csv", h0=h0, **angles)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("a,b,c\n1,2,3\n", "header must name columns t, x and h"),
        ("t,x,h\n0,0.1,1\n0,0.2,1\n", "at least 2"),
        ("t,x,h\n0,0.1,-1\n0,0.2,1\n1,0.1,1\n1,0.2,1\n", "non-negative"),
        ("t,x,h\n0,0.1,1\n0,0.2,nan\n1,0.1,1\n1,0.2,1\n", "finite"),
        ("t,x,h\n0,0.1,1,5\n", "header names 3 columns"),
        # the line of a field Python's float reads and numpy's does not (it said "row 1")
        ("t,x,h\n0,0.1,1\n0,0.2,1_0\n", r"line 3, column h: '1_0' is not a number"),
        # a spreadsheet's export in another locale: the separator is named
        ("t;x;h\n0;0,1;1\n", r"got 't;x;h' \(its fields are separated by ';': skgranular"),
        ("t\tx\th\n0\t0.1\t1\n", r"\(its fields are separated by '\\t'"),
    ],
)
def test_bad_files_get_clear_errors(tmp_path, content, match):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_profiles(path)


def test_bad_paths(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_profiles(tmp_path / "missing.csv")
    other = tmp_path / "p.txt"
    other.write_text("t,x,h\n")
    with pytest.raises(ValueError, match=r"must end in \.csv or \.npz"):
        load_profiles(other)
    # a number or a list of paths raised os.fsdecode's "expected str, bytes or
    # os.PathLike object, not int", naming neither the argument nor the value
    for bad in (3, [str(other)]):
        with pytest.raises(TypeError, match=r"^path must be a str or path-like, got "):
            load_profiles(bad)


def test_csv_from_elsewhere_needs_no_trailer(tmp_path, small_collapses):
    """Only a CSV that says it was written by skgranular must end with its trailer;
    others, with or without comment lines, load as before."""
    traj = small_collapses[0]
    short = type(traj)(t=traj.t[:5], x=traj.x, h=traj.h[:5], u=traj.u[:5], column_width=0.3)
    path = tmp_path / "lab.csv"
    write_csv(path, short)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "# measured in the lab\n" + "".join(lines[1:]))
    back = load_profiles(path, dx=traj.dx)
    np.testing.assert_allclose(back.h, short.h[:, : back.x.size], atol=1e-12)


def test_save_profiles_csv_ends_with_its_row_count(tmp_path, small_collapses):
    from skgranular.io import save_profiles

    traj = small_collapses[1]
    path = tmp_path / "c.csv"
    save_profiles(traj, path)
    lines = path.read_text().splitlines()
    assert lines[0] == "t,x,h,u" and lines[1].startswith("# written by skgranular")
    assert lines[-1] == f"# end: {traj.h.size} rows" == f"# end: {len(lines) - 3} rows"
    np.testing.assert_array_equal(load_profiles(path, dx=traj.dx).t, traj.t)


def test_times_too_close_for_the_estimated_velocity_are_named(tmp_path):
    """Not "u must be finite": the cause, two times too close, is named."""
    path = tmp_path / "close.csv"
    rows = [
        (t, x, h)
        for t, hs in ((0.0, (1, 1, 0, 0)), (1e-310, (1, 0.5, 0.5, 0)))
        for x, h in zip((0.1, 0.3, 0.5, 0.7), hs, strict=True)
    ]
    path.write_text("t,x,h\n" + "".join(f"{t!r},{x},{h}\n" for t, x, h in rows))
    with pytest.raises(ValueError, match=r"close.csv.*times t=0.0 and t=1e-310 are too close"):
        load_profiles(path)


def test_default_column_width_is_the_wet_extent_without_round_off(tmp_path):
    """Interpolating onto the grid leaves round-off (1e-12) in the first dry cell, and the
    finest difference of positions written with round-off undershoots the spacing: neither
    may widen the column by a cell (A = 1.003 read as 0.983 before)."""
    traj = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05)
    path = tmp_path / "p.npz"
    np.savez(path, t=traj.t, x=traj.x, h=traj.h)
    back = load_profiles(path)
    assert back.column_width == pytest.approx(0.5, rel=1e-12)
    assert back.aspect_ratio == pytest.approx(traj.aspect_ratio, rel=1e-12)
    # a long grid: the centres must not drift from the samples (1e-6 of a cell at 3e5)
    x = (np.arange(30_000) + 0.5) * 0.01
    h = np.stack([(x < 60.0).astype(float), (x < 61.0) * 0.9])
    long = tmp_path / "long.npz"
    np.savez(long, t=[0.0, 0.1], x=x, h=h)
    back = load_profiles(long)
    assert back.dx == pytest.approx(0.01, rel=1e-14)
    assert back.column_width == pytest.approx(60.0, rel=1e-12)
    assert np.array_equal(back.h[0] > 0, h[0, : back.x.size] > 0)


def test_uniform_bins_written_with_few_digits_are_read_on_their_own_grid(tmp_path):
    """Bins of 2.7 mm written to 0.1 mm: their finest difference (2.6 mm) undershoots the
    spacing by 4 %, and the profiles were interpolated onto that finer grid, which
    drifts from the bins by a cell every 27; they are read on the bins' own grid."""
    spacing, n_bins = 0.0027, 200
    x = np.round((np.arange(n_bins) + 0.5) * spacing, 4)
    heights = np.array([0.6 - x * s for s in (0.0, 0.5, 0.8)])
    rows = [
        f"{t:g},{xi:.4f},{hi:.6f}"
        for t, h in zip((0.0, 0.1, 0.2), heights, strict=True)
        for xi, hi in zip(x, h, strict=True)
    ]
    path = tmp_path / "bins.csv"
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    # the last bin, wet, lies beyond the grid's last face: left out, and said so
    with pytest.warns(UserWarning, match=r"bins.csv.*samples beyond it hold material"):
        traj = load_profiles(path)
    assert traj.dx == pytest.approx(spacing, rel=1e-3)
    assert traj.x.size == n_bins - 1  # from the wall to the last sample, as before
    # each cell is the bin at its place: the heights are the file's (to the 0.05 mm the
    # positions are off by, times the slope), not a mix of two bins
    np.testing.assert_allclose(traj.h, heights[:, : n_bins - 1], atol=1e-4)


def test_material_beyond_the_grids_last_face_is_warned_of_not_dropped_in_silence(tmp_path):
    """Bins written at their centres: the grid ends at the last sample, half a bin short
    of the last bin's right edge, so the last bin is not a cell; wet, its material was
    dropped without a word (a tenth of the mass here)."""
    x = (np.arange(10) + 0.5) * 0.01
    heights = (np.where(x < 0.03, 0.1, 0.0), np.full(10, 0.03))
    rows = [
        f"{t},{xi:.4f},{hi}"
        for t, h in zip((0, 0.1), heights, strict=True)
        for xi, hi in zip(x, h, strict=True)
    ]
    path = tmp_path / "wet.csv"
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    match = r"wet.csv.*grid ends at x=0.09.*1 of 2 profiles \(h=0.03 at x=0.095, t=0.1\)"
    with pytest.warns(UserWarning, match=match):
        traj = load_profiles(path)
    assert traj.x.size == 9
    mass = traj.h.sum(axis=1) * traj.dx
    assert mass[1] == pytest.approx(0.9 * mass[0])  # what the warning is about
    # a dry sample beyond the last, as the warning says: the grid holds every bin
    rows += [f"{t},0.1050,0" for t in (0, 0.1)]
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = load_profiles(path)
    assert traj.x.size == 10
    np.testing.assert_allclose(traj.h.sum(axis=1) * traj.dx, 0.003)
    # dry samples beyond the grid, the solver's own profiles: no warning
    x = (np.arange(6) + 0.5) * 0.1
    dry = np.array([[1, 1, 1, 0, 0, 0], [0.8, 0.7, 0.5, 0.3, 0.1, 0]])
    np.savez(tmp_path / "dry.npz", t=[0.0, 0.1], x=x, h=dry)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_profiles(tmp_path / "dry.npz").x.size == 5
