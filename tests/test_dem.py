"""The reduction of discs to depth-averaged profiles, and the shipped DEM dataset."""

import math
import os
import sys
import warnings

import numpy as np
import pytest
from scipy.integrate import quad
from skgranular.dem import (
    DEM_ASPECT_RATIOS,
    dem_data_dir,
    load_dem_collapses,
    load_dem_metadata,
    particles_to_profiles,
)

from skgranular import load_profiles


def chord_area(xc, r, a, b):
    """Area of the disc (centre xc, radius r) between the lines x = a and x = b, by
    quadrature of its chord length 2 sqrt(r^2 - s^2) (with s = r sin(theta), a smooth
    integrand 2 r^2 cos^2(theta)): independent of the segment formula."""
    lo, hi = max(a, xc - r), min(b, xc + r)
    if hi <= lo:
        return 0.0
    t0, t1 = (math.asin(min(1.0, max(-1.0, (v - xc) / r))) for v in (lo, hi))
    return quad(lambda t: 2 * r * r * math.cos(t) ** 2, t0, t1, epsabs=0, epsrel=1e-13)[0]


def random_discs(seed, n_frames=4, n_discs=300, bin_width=0.05):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.005, 0.06, n_discs)  # up to more than two bins across
    x = rng.uniform(0, 1.0, (n_frames, n_discs)) + r
    # a quarter of the discs centred exactly on bin edges
    x[:, ::4] = bin_width * rng.integers(1, 20, (n_frames, x[:, ::4].shape[1]))
    vx = rng.normal(size=x.shape)
    return x, r, vx


@pytest.mark.parametrize("seed", range(5))
def test_mass_is_the_disc_area_to_round_off(seed):
    b, phi = 0.05, 0.83
    x, r, vx = random_discs(seed, bin_width=b)
    _, h, _ = particles_to_profiles(x, r, vx, bin_width=b, packing_fraction=phi)
    total = np.pi * np.sum(r**2)
    np.testing.assert_allclose(h.sum(axis=1) * b * phi, total, rtol=1e-14, atol=0)


def test_discs_beyond_the_last_bin_are_refused_naming_count_and_range():
    """They went whole into the last bin: data moved without a word."""
    b = 0.1
    x = np.array([0.02, 0.55, 0.95])  # the first pokes past the wall, the others past the end
    r = np.array([0.04, 0.03, 0.08])
    match = (
        r"^2 disc position\(s\) reach beyond the binned domain \[0, 0.5\] \(n_bins=5 of "
        r"bin_width=0.1\): their right edges x \+ radius lie from 0.58 to 1.03 \(first: disc 1 "
        r"in frame 0, x=0.55\); give n_bins >= 11, or leave n_bins out to bin every disc.$"
    )
    with pytest.raises(ValueError, match=match):
        particles_to_profiles(x, r, np.zeros(3), bin_width=b, packing_fraction=1, n_bins=5)
    # the example: a disc at x = 50 and 30 bins of 1, in the second of two frames
    frames = np.array([[0.5, 1.5], [0.5, 50.0]])
    match = r"^1 disc .* \[0, 30\] .* from 50.1 to 50.1 \(first: disc 1 in frame 1, x=50.0\); "
    with pytest.raises(ValueError, match=match + "give n_bins >= 51"):
        particles_to_profiles(frames, [0.1, 0.1], 0 * frames, bin_width=1.0,
                              packing_fraction=1.0, n_bins=30)  # fmt: skip


def test_discs_within_the_bins_keep_their_area_in_place():
    """The neighbours of the refused case: a disc touching the last edge exactly is
    inside, and the part of a disc against the wall that lies beyond it is in bin 0."""
    b = 0.1
    x = np.array([0.02, 0.45])
    r = np.array([0.04, 0.05])  # 0.45 + 0.05 = 0.5, the last edge
    assert x[1] + r[1] == 5 * b
    _, h, _ = particles_to_profiles(x, r, np.zeros(2), bin_width=b, packing_fraction=1, n_bins=5)
    np.testing.assert_allclose(h.sum() * b, np.pi * np.sum(r**2), rtol=1e-14)
    assert h[0] * b == pytest.approx(np.pi * 0.04**2, rel=1e-14)
    assert h[4] * b == pytest.approx(np.pi * 0.05**2, rel=1e-14)
    np.testing.assert_array_equal(h[1:4], 0.0)
    # without n_bins every disc is binned, the last edge beyond the rightmost disc
    centres, h, _ = particles_to_profiles([0.02, 50.0], [0.04, 0.1], [0, 0], bin_width=1.0,
                                          packing_fraction=1.0)  # fmt: skip
    assert centres.size == 51  # the disc on the edge at 50 is halved between two bins
    np.testing.assert_allclose(h[49:], np.pi * 0.01 / 2, rtol=1e-12)


def test_split_areas_match_quadrature():
    b, phi = 0.05, 0.7
    x, r, vx = random_discs(7, n_frames=1, n_discs=40, bin_width=b)
    x, vx = x[0], vx[0]
    centres, h, u = particles_to_profiles(x, r, vx, bin_width=b, packing_fraction=phi)
    ref_area = np.zeros(centres.size)
    ref_mom = np.zeros(centres.size)
    for xc, rc, vc in zip(x, r, vx, strict=True):
        for k in range(centres.size):
            a = chord_area(xc, rc, k * b, (k + 1) * b)
            ref_area[k] += a
            ref_mom[k] += a * vc
    np.testing.assert_allclose(h * b * phi, ref_area, rtol=1e-11, atol=1e-16)
    wet = ref_area > 0
    np.testing.assert_allclose(u[wet], ref_mom[wet] / ref_area[wet], rtol=1e-11, atol=1e-14)
    assert np.all(u[~wet] == 0)


@pytest.mark.parametrize("shift", [0.0, 0.5, 0.137])
def test_uniform_packing_gives_its_height(shift):
    """A square lattice of pitch p, packing fraction pi r^2 / p^2: every bin of width p
    holds one lattice column's worth of area, whichever way the discs straddle edges."""
    p, r, rows, cols = 0.01, 0.004, 12, 20
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    x = (i.ravel() + shift + 0.5) * p
    phi = np.pi * r**2 / p**2
    _, h, _ = particles_to_profiles(
        x, np.full(x.size, r), np.zeros(x.size), bin_width=p, packing_fraction=phi
    )
    height = rows * p
    interior = slice(1, cols - 1)
    np.testing.assert_allclose(h[interior], height, rtol=1e-12)
    # two lattice columns per bin of width 2p, the lattice aligned: every bin exactly
    x2 = (i.ravel() + 0.5) * p
    _, h2, _ = particles_to_profiles(
        x2, np.full(x.size, r), np.zeros(x.size), bin_width=2 * p, packing_fraction=phi
    )
    np.testing.assert_allclose(h2, height, rtol=1e-12)


def test_velocity_is_the_area_weighted_mean():
    # bin [0, 1): a whole disc of radius 0.2 (vx = 1) and the left half of one of
    # radius 0.4 centred on the edge (vx = 4); bin [1, 2): the right half only
    x = np.array([0.5, 1.0])
    r = np.array([0.2, 0.4])
    _, h, u = particles_to_profiles(x, r, [1.0, 4.0], bin_width=1.0, packing_fraction=1.0, n_bins=3)
    a1, a2 = np.pi * 0.04, np.pi * 0.16 / 2
    assert u[0] == pytest.approx((a1 * 1 + a2 * 4) / (a1 + a2), rel=1e-12)
    assert u[1] == pytest.approx(4.0, rel=1e-12)
    assert u[2] == 0.0 and h[2] == 0.0
    # a rigid translation: u is the common velocity wherever there is material
    x, rr, _ = random_discs(3, n_frames=2)
    _, h, u = particles_to_profiles(
        x, rr, np.full(x.shape, -0.3), bin_width=0.05, packing_fraction=0.8
    )
    np.testing.assert_allclose(u[h > 0], -0.3, rtol=1e-12)
    assert np.all(u[h == 0] == 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"bin_width": 0.0}, "bin_width"),
        ({"bin_width": float("nan")}, "bin_width"),
        ({"packing_fraction": 1.5}, "packing_fraction"),
        ({"packing_fraction": -0.1}, "packing_fraction"),
        ({"n_bins": 0}, "n_bins"),
        ({"n_bins": 2.5}, "n_bins"),
        ({"x": [[0.1, 0.2]]}, "x holds 2 discs"),
        ({"x": [-0.1, 0.2, 0.3]}, "x must be at or beyond the wall"),
        ({"x": [0.1, np.nan, 0.3]}, "x must be finite"),
        ({"vx": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}, "vx must have the shape of x"),
        ({"radius": [0.01, 0.0, 0.01]}, "radius must be positive"),
        ({"radius": [0.01, np.inf, 0.01]}, "radius must be positive and finite, found inf"),
        ({"x": [0.1, 0.2, 1e12]}, r"bin_width=0.05 gives 1 frame\(s\) of 2e\+13 bins"),
        ({"n_bins": 10**12}, r"1e\+12 bins.*more than 2e\+07 values"),
        ({"bin_width": 1e-7}, r"bin_width=1e-07 is 2e\+05 times narrower than the largest disc"),
        ({"radius": [[0.01, 0.01, 0.01]]}, "radius must have shape"),
    ],
)
def test_bad_input_is_a_value_error_naming_the_argument(kwargs, match):
    args = {
        "x": [0.1, 0.2, 0.3],
        "radius": [0.01, 0.01, 0.01],
        "vx": [0.0, 0.0, 0.0],
        "bin_width": 0.05,
        "packing_fraction": 0.8,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        particles_to_profiles(args.pop("x"), args.pop("radius"), args.pop("vx"), **args)


def test_bin_width_of_the_wrong_type_is_a_type_error():
    with pytest.raises(TypeError, match="bin_width"):
        particles_to_profiles([0.1], [0.01], [0.0], bin_width="5", packing_fraction=0.8)


# -- the shipped dataset ------------------------------------------------------------


def test_dataset_holds_six_columns_from_a_half_to_two():
    meta = load_dem_metadata()
    columns = meta["columns"]
    assert tuple(c["aspect_ratio_nominal"] for c in columns) == DEM_ASPECT_RATIOS
    for c in columns:
        assert c["aspect_ratio"] == pytest.approx(c["aspect_ratio_nominal"], rel=0.05)
        assert 0.07 < c["h0"] < 0.1
        assert 600 <= c["n_discs"] <= 2300
        assert 0.7 < c["packing_fraction"] < 0.9
        # phi = disc area / (h0 l0), as the reduction assumes
        assert c["packing_fraction"] == pytest.approx(
            c["disc_area_m2"] / (c["h0"] * c["l0"]), rel=1e-12
        )
        assert os.path.getsize(os.path.join(dem_data_dir(), c["file"])) < 1_000_000


@pytest.mark.parametrize("record", load_dem_metadata()["columns"], ids=lambda c: c["file"])
def test_each_file_loads_through_load_profiles_with_its_mass_constant(record):
    path = os.path.join(dem_data_dir(), record["file"])
    traj = load_profiles(path, h0=record["h0"], column_width=record["l0"])
    assert traj.aspect_ratio == pytest.approx(record["aspect_ratio"], rel=1e-9)
    mass = traj.mass()
    # by construction of the reduction: the disc area, the same at every frame
    np.testing.assert_allclose(mass, mass[0], rtol=1e-12, atol=0)
    # in scaled units the column's mass is L (h0 = 1): disc area / (phi h0 l0) = 1
    assert mass[0] == pytest.approx(traj.column_width, rel=1e-9)
    # the initial profile is a column of height ~1 (h0) and width L: full bins inside
    # the column, empty ones beyond the bin that the gate cuts
    half = 0.5 * traj.dx
    inside, beyond = traj.x + half <= traj.column_width, traj.x - half >= traj.column_width
    assert inside.sum() >= 8
    assert np.mean(traj.h[0, inside]) == pytest.approx(1.0, abs=0.03)
    assert np.all(np.abs(traj.h[0, inside][1:] - 1) < 0.15)  # the wall bin packs looser
    # beyond the gate only the discs' overlap with it (a few micrometres) shows
    assert np.all(traj.h[0, beyond] < 1e-3)
    assert np.all(np.abs(traj.u[0]) < 1e-2)
    # the deposit has spread beyond the gate
    assert traj.front_position()[-1] > 1.3 * traj.column_width


def test_load_dem_collapses_scales_with_the_angles_given():
    a = load_dem_collapses([1.0, 2.0])
    b = load_dem_collapses([1.0], internal_friction_angle=35.0, basal_friction_angle=25.0)
    assert [round(t.settings["dem"]["aspect_ratio_nominal"], 2) for t in a] == [1.0, 2.0]
    # the same data in metres and seconds whichever scaling (eq. 3 undone)
    sa, sb = a[0].settings["scaling"], b[0].settings["scaling"]
    h0 = a[0].settings["dem"]["h0"]
    np.testing.assert_allclose(a[0].h * h0, b[0].h * h0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a[0].x * sa["length_m"], b[0].x * sb["length_m"], rtol=1e-12)
    np.testing.assert_allclose(a[0].t * sa["time_s"], b[0].t * sb["time_s"], rtol=1e-12)
    np.testing.assert_allclose(
        a[0].u * sa["velocity_m_s"], b[0].u * sb["velocity_m_s"], rtol=1e-9, atol=1e-12
    )
    # against the raw file in metres: the heights are the file's over h0
    raw = np.load(os.path.join(dem_data_dir(), a[0].settings["dem"]["file"]))
    np.testing.assert_allclose(a[0].h * h0, raw["h"][:, : a[0].x.size], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a[0].t * sa["time_s"], raw["t"], rtol=1e-12, atol=1e-15)
    assert a[0].column_width != pytest.approx(b[0].column_width, rel=1e-3)
    # the recorded physical column undoes the scaling the same way
    phys = b[0].to_physical()
    np.testing.assert_allclose(phys.h, raw["h"][:, : a[0].x.size], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(phys.x, raw["x"][: a[0].x.size], rtol=1e-12)
    with pytest.raises(ValueError, match="aspect_ratios"):
        load_dem_collapses([0.6])
    with pytest.raises(ValueError, match="aspect_ratios"):
        load_dem_collapses(1.0)


@pytest.mark.skipif(sys.version_info < (3, 11), reason="tomllib")
def test_the_data_files_are_package_data():
    import fnmatch
    from pathlib import Path

    import tomllib

    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    globs = tomllib.loads(pyproject.read_text())["tool"]["setuptools"]["package-data"]
    patterns = globs["skgranular.datasets"]
    for name in os.listdir(dem_data_dir()):
        assert any(fnmatch.fnmatch(f"dem/{name}", pat) for pat in patterns), name


def test_a_disc_beyond_the_last_bin_is_refused_whatever_its_distance():
    """Its first bin was cast to an integer before clipping: a disc at x = 1e300 wrapped
    to bin 0, with a numpy RuntimeWarning; then it went to the last bin; now it is named."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"^1 disc position\(s\) reach beyond .* 1e\+300"):
            particles_to_profiles(
                [0.125, 1e300], [0.01, 0.01], [0.0, 0.0], bin_width=0.05, packing_fraction=1.0,
                n_bins=4,
            )  # fmt: skip


@pytest.mark.parametrize("loader", ["collapses", "benchmark"])
def test_equal_friction_angles_are_refused_not_loaded_without_their_column(loader):
    # the runs loaded with no physical column, and calibrate="auto" then skipped them in
    # silence; PhysicalColumn refuses a base as frictional as the material
    from skgranular.io.dem_benchmark import load_dem_benchmark

    angles = {"internal_friction_angle": 25.0, "basal_friction_angle": 25.0}
    with pytest.raises(ValueError, match="basal_friction_angle must be below"):
        if loader == "collapses":
            load_dem_collapses(**angles)
        else:
            load_dem_benchmark("glass", [0.5], **angles)
    [run] = load_dem_collapses([1.0], internal_friction_angle=25.0, basal_friction_angle=24.0)
    assert run.settings["physical_column"]["basal_friction_angle"] == 24.0
