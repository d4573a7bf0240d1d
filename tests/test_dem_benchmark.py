"""The DEM benchmark loads with its replicas; the mean and spread are those of the files."""

import os

import numpy as np
import pytest

from skgranular.core._npz import read_npz_arrays
from skgranular.io.dem_benchmark import (
    _benchmark_dir,
    dem_benchmark_materials,
    load_dem_benchmark,
    load_dem_benchmark_metadata,
)

MATERIALS = dem_benchmark_materials()


def test_the_benchmark_ships_at_least_the_glass_material():
    assert "glass" in MATERIALS


@pytest.mark.parametrize("material", MATERIALS)
def test_held_out_columns_have_three_replicas_and_every_run_keeps_its_mass(material):
    meta = load_dem_benchmark_metadata(material)
    for column in load_dem_benchmark(material):
        held_out = column.aspect_ratio in meta["held_out"]
        assert column.n_replicas == (meta["replicas_held_out"] if held_out else 1)
        assert len({r["seed"] for r in column.records}) == column.n_replicas
        for traj in column.replicas:
            mass = traj.mass()
            np.testing.assert_allclose(mass, mass[0], rtol=1e-12)
        # the mean's mass is the mean of the replicas' masses, in metres, at every frame
        # (a replica at rest before the others standing at its last profile)
        runs = [_read(material, r) for r in column.records]
        n_t, b = column.mean.t.size, column.records[0]["bin_width_m"]
        si_mass = np.array(
            [[run["h"][min(i, run["t"].size - 1)].sum() * b for i in range(n_t)] for run in runs]
        )
        h0 = np.mean([r["h0"] for r in column.records])
        np.testing.assert_allclose(
            column.mean.h.sum(axis=1) * h0 * b, si_mass.mean(axis=0), rtol=1e-12
        )


def _read(material, record):
    return read_npz_arrays(os.path.join(_benchmark_dir(), material, record["file"]))


@pytest.mark.parametrize("material", MATERIALS)
def test_mean_and_spread_are_those_of_the_files(material):
    held = [c for c in load_dem_benchmark(material) if c.n_replicas > 1]
    assert held, "no column with replicas"
    column = held[0]
    runs = [_read(material, r) for r in column.records]
    n = min(run["t"].size for run in runs)  # every replica still has its own frame here
    h = np.stack([run["h"][:n] for run in runs])
    h0 = np.mean([r["h0"] for r in column.records])
    np.testing.assert_allclose(column.mean.h[:n], h.mean(axis=0) / h0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(column.spread[:n], h.std(axis=0, ddof=1) / h0, atol=1e-15)
    assert column.mean.t.size == max(run["t"].size for run in runs)
    single = [c for c in load_dem_benchmark(material) if c.n_replicas == 1]
    assert all(not c.spread.any() for c in single)


def test_unknown_materials_and_columns_are_named():
    with pytest.raises(ValueError, match="material must be one of .*'glass'.*got 'cheese'"):
        load_dem_benchmark("cheese")
    with pytest.raises(ValueError, match=r"no column of nominal aspect ratio 5\.0"):
        load_dem_benchmark("glass", [5.0])
    with pytest.raises(ValueError, match="aspect_ratios must be a sequence"):
        load_dem_benchmark("glass", 3.0)


@pytest.mark.parametrize("material", MATERIALS)
def test_the_noise_floor_is_each_replicas_error_against_the_mean(material):
    for column in load_dem_benchmark(material):
        if column.n_replicas == 1:
            assert column.replica_rmse == (0.0,)
            continue
        runs = [_read(material, r) for r in column.records]
        n = min(run["t"].size for run in runs)
        h0 = np.mean([r["h0"] for r in column.records])
        assert all(e > 0 for e in column.replica_rmse)
        # at least as large as the error over the frames every replica has
        mean = column.mean.h * h0
        for run, error in zip(runs, column.replica_rmse, strict=True):
            wet = (run["h"][:n] > 0).any(axis=0) | (mean > 0).any(axis=0)
            partial = np.sqrt(np.mean(((run["h"][1:n] - mean[1:n])[:, wet] / h0) ** 2))
            total_frames = column.mean.t.size - 1
            assert error**2 * total_frames >= partial**2 * (n - 1) * (1 - 1e-9)
        break
