"""The DEM benchmark: columns of several materials, tall ones too, with replicas.

``benchmarks/dem/run_dem.py --benchmark`` collapses 2D columns of polydisperse discs of
each material (``benchmarks/dem/README.md`` states every contact parameter) at aspect
ratios 0.5 to 8, every column at least 16 mean diameters wide, and runs each held-out
column with three seeds.  Replicas differ only in the packing, so their spread is the
data's own noise floor: a forecast cannot be judged more finely than they agree.

:func:`load_dem_benchmark` returns, per column, a :class:`DEMColumn`: the replicas
scaled with eq. 3 (each through its own measured h0, as
:func:`~skgranular.load_dem_collapses` scales the shipped columns), their mean and
their spread.  The replicas of a column share the bins (5 mm from the wall) and the
frames (every 5 ms); the mean and spread are taken in metres over the replicas, a
replica that came to rest sooner standing at its last profile, and scaled with the
replicas' mean h0.
"""

from __future__ import annotations

import json
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skgranular.core._npz import read_npz_arrays
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    Scales,
)
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.io.dem import check_ratio, dem_data_dir, record_scaling
from skgranular.io.profiles import load_profiles

__all__ = [
    "DEMColumn",
    "dem_benchmark_materials",
    "load_dem_benchmark",
    "load_dem_benchmark_metadata",
    "load_dem_benchmark_split",
]

_METADATA = "metadata.json"


def _benchmark_dir() -> str:
    return os.path.join(os.path.dirname(dem_data_dir()), "dem_benchmark")


def dem_benchmark_materials() -> list[str]:
    """The materials of the shipped DEM benchmark, by name.

    Returns
    -------
    list of str

    Examples
    --------
    >>> from skgranular.io.dem_benchmark import dem_benchmark_materials
    >>> "glass" in dem_benchmark_materials()
    True
    """
    root = _benchmark_dir()
    if not os.path.isdir(root):
        return []
    return sorted(
        name for name in os.listdir(root) if os.path.isfile(os.path.join(root, name, _METADATA))
    )


@dataclass(frozen=True, eq=False)
class DEMColumn:
    """The replicas of one column of the DEM benchmark, their mean and their spread.

    Made by :func:`load_dem_benchmark`; the parameters are its attributes.

    Parameters
    ----------
    material : str
        The material's name.
    aspect_ratio : float
        The nominal aspect ratio ``h0 / l0``.
    replicas : tuple of CollapseTrajectory
        Every run of the column, each scaled with eq. 3 through its own measured h0.
    mean : CollapseTrajectory
        The pointwise mean of the replicas' heights, and their mass-weighted mean
        velocity, scaled with the replicas' mean h0; its settings record the replicas.
    spread : ndarray of shape mean.h.shape
        The standard deviation of the replicas' heights about ``mean.h`` (scaled with
        the same h0; ``ddof=1``), zero where there is one replica.
    records : tuple of dict
        Each replica's record in the material's metadata (seed, h0, l0, discs, times).
    replica_rmse : tuple of float
        Each replica's RMSE of heights against ``mean`` over h0 (eq. 18: every frame after
        the first, the bins wet at some time in either), on the replicas' common bins:
        the data's own noise floor.

    Attributes
    ----------
    n_replicas : int
        How many runs of the column there are.

    Examples
    --------
    >>> from skgranular.io.dem_benchmark import load_dem_benchmark
    >>> [column] = load_dem_benchmark("glass", [0.75])
    >>> column.n_replicas == len(column.replicas) > 1, column.spread.shape == column.mean.h.shape
    (True, True)
    """

    material: str
    aspect_ratio: float
    replicas: tuple[CollapseTrajectory, ...]
    mean: CollapseTrajectory
    spread: np.ndarray
    records: tuple[dict, ...]
    replica_rmse: tuple[float, ...]

    @property
    def n_replicas(self) -> int:
        """How many runs of the column there are."""
        return len(self.replicas)


def load_dem_benchmark_metadata(material: str) -> dict:
    """The metadata of one material of the benchmark: its parameters and every run.

    Parameters
    ----------
    material : str
        One of :func:`dem_benchmark_materials`.

    Returns
    -------
    dict
        The material's ``metadata.json``: its ``"parameters"``, ``"aspect_ratios"``, the
        ``"held_out"`` columns and a record of every run.

    Raises
    ------
    ValueError
        For an unknown material.

    Examples
    --------
    >>> from skgranular.io.dem_benchmark import load_dem_benchmark_metadata
    >>> meta = load_dem_benchmark_metadata("glass")
    >>> meta["material"], 0.75 in meta["held_out"]
    ('glass', True)
    """
    materials = dem_benchmark_materials()
    if material not in materials:
        raise ValueError(f"material must be one of {materials}, got {material!r}.")
    with open(os.path.join(_benchmark_dir(), material, _METADATA), encoding="utf-8") as fh:
        return json.load(fh)


def _mean_and_spread(records: list[dict], folder: str) -> tuple[dict, np.ndarray, list]:
    """The mean profiles of a column's runs in SI units, the spread of their heights and
    each run's eq. 18 error against the mean (over the mean h0)."""
    runs = [read_npz_arrays(os.path.join(folder, r["file"])) for r in records]
    x = runs[0]["x"]
    if any(run["x"].shape != x.shape or not np.array_equal(run["x"], x) for run in runs):
        raise ValueError(f"the runs {[r['file'] for r in records]} do not share their bins.")
    longest = max(runs, key=lambda run: run["t"].size)["t"]
    n_t = longest.size
    h = np.empty((len(runs), n_t, x.size))
    q = np.empty_like(h)
    for k, run in enumerate(runs):
        n = run["t"].size
        if not np.allclose(run["t"], longest[:n], rtol=0, atol=1e-9):
            raise ValueError(f"the run {records[k]['file']} has frames at other times.")
        h[k, :n], q[k, :n] = run["h"], run["h"] * run["u"]
        h[k, n:], q[k, n:] = run["h"][-1], 0.0  # at rest: its last profile stands
    h_mean = h.mean(axis=0)
    q_mean = q.mean(axis=0)
    u_mean = np.divide(q_mean, h_mean, out=np.zeros_like(h_mean), where=h_mean > 0)
    spread = h.std(axis=0, ddof=1) if len(runs) > 1 else np.zeros_like(h_mean)
    h0 = float(np.mean([r["h0"] for r in records]))
    errors = []
    for hk in h:
        footprint = (hk > 0).any(axis=0) | (h_mean > 0).any(axis=0)
        diff = (hk[1:] - h_mean[1:])[:, footprint] / h0
        errors.append(float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0)
    return {"t": longest, "x": x, "h": h_mean, "u": u_mean}, spread, errors


def load_dem_benchmark(
    material: str = "glass",
    aspect_ratios: Sequence[float] | None = None,
    *,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
    g: float = 9.81,
) -> list[DEMColumn]:
    """The columns of one material of the DEM benchmark, with their replicas.

    Parameters
    ----------
    material : str, default="glass"
        One of :func:`dem_benchmark_materials`.
    aspect_ratios : sequence of float, optional
        Nominal aspect ratios of the columns; all the material's by default.
    internal_friction_angle, basal_friction_angle : float, default=27.4, 22.0
        The angles of eq. 3 the columns are scaled with, in degrees.
    g : float, default=9.81
        Gravitational acceleration, m/s^2.

    Returns
    -------
    list of DEMColumn
        In the order asked, or of increasing aspect ratio.

    Raises
    ------
    ValueError
        For a material or an aspect ratio the benchmark does not hold, naming what it
        holds.

    Examples
    --------
    >>> from skgranular.io.dem_benchmark import load_dem_benchmark
    >>> [column] = load_dem_benchmark("glass", [3.0])
    >>> column.n_replicas, column.mean.h.shape == column.spread.shape
    (3, True)
    """
    meta = load_dem_benchmark_metadata(material)
    folder = os.path.join(_benchmark_dir(), material)
    angles = {
        "internal_friction_angle": internal_friction_angle,
        "basal_friction_angle": basal_friction_angle,
        "g": g,
    }
    return _columns_of(meta, folder, aspect_ratios, angles)


def _ordered(angles: dict) -> tuple[float, float, float]:
    """``phi``, ``delta`` and ``g`` of the scaling arguments, by name."""
    return angles["internal_friction_angle"], angles["basal_friction_angle"], angles["g"]


def _columns_of(meta: dict, folder: str, aspect_ratios, angles: dict) -> list[DEMColumn]:
    """The columns of ``aspect_ratios`` (all by default) whose runs ``meta["runs"]``
    records, their files in ``folder`` (the benchmark's layout), scaled with ``angles``."""
    material = meta["material"]
    by_ratio: dict[float, list[dict]] = {}
    for record in meta["runs"]:
        by_ratio.setdefault(float(record["aspect_ratio_nominal"]), []).append(record)
    if aspect_ratios is None:
        aspect_ratios = sorted(by_ratio)
    elif np.ndim(aspect_ratios) == 0:
        raise ValueError(f"aspect_ratios must be a sequence of numbers, got {aspect_ratios!r}.")
    out = []
    for k, a in enumerate(aspect_ratios):
        check_ratio(k, a)
        records = by_ratio.get(float(a)) if isinstance(a, numbers.Real) else None
        if not records:
            raise ValueError(
                f"aspect_ratios: the {material} benchmark holds no column of nominal aspect "
                f"ratio {a!r}; it holds {sorted(by_ratio)}."
            )
        records = sorted(records, key=lambda r: r["replica"])
        replicas = []
        for r in records:
            traj = load_profiles(
                os.path.join(folder, r["file"]), h0=r["h0"], column_width=r["l0"], **angles
            )
            traj.settings["dem"] = dict(r)
            traj.t_rest = float(traj.t[-1]) if r.get("at_rest", True) else None
            record_scaling(traj, r["h0"], r["l0"], *_ordered(angles))
            replicas.append(traj)
        means, spread, errors = _mean_and_spread(records, folder)
        h0 = float(np.mean([r["h0"] for r in records]))
        l0 = float(records[0]["l0"])
        phi, delta, g = _ordered(angles)
        scales = Scales.of(h0, phi, delta, g)
        scaled = scales.to_model(**means)
        mean = CollapseTrajectory(
            t=scaled["t"],
            x=scaled["x"],
            h=scaled["h"],
            u=scaled["u"],
            column_width=float(scales.to_model(x=[l0])["x"][0]),
            settings={
                "source": "DEM benchmark, mean of replicas",
                "material": material,
                "replicas": [r["file"] for r in records],
                "h0": h0,
                "l0": l0,
            },
            t_rest=float(scaled["t"][-1]) if all(r.get("at_rest", True) for r in records) else None,
        )
        record_scaling(mean, h0, l0, phi, delta, g)
        out.append(
            DEMColumn(
                material,
                float(a),
                tuple(replicas),
                mean,
                spread / h0,
                tuple(records),
                tuple(errors),
            )
        )
    return out


def load_dem_benchmark_split(
    material: str = "glass", **scaling: float
) -> tuple[list[DEMColumn], list[DEMColumn]]:
    """The training and the held-out columns of one material, as the benchmark splits them.

    The held-out columns are those the metadata names (``"held_out"``, the ones with
    replicas); every other column trains.  A protocol that learns from the first list
    alone never reads a held-out file before it forecasts.

    Parameters
    ----------
    material : str, default="glass"
        One of :func:`dem_benchmark_materials`.
    **scaling : float
        ``internal_friction_angle``, ``basal_friction_angle`` and ``g``, as
        :func:`load_dem_benchmark` takes them.

    Returns
    -------
    train : list of DEMColumn
        The training columns, of increasing aspect ratio.
    held_out : list of DEMColumn
        The held-out columns, of increasing aspect ratio.

    Examples
    --------
    >>> from skgranular.io.dem_benchmark import load_dem_benchmark_split
    >>> train, held_out = load_dem_benchmark_split("glass")
    >>> [c.aspect_ratio for c in train], [c.aspect_ratio for c in held_out]
    ([0.5, 1.0, 2.0, 4.0, 8.0], [0.75, 1.5, 3.0, 6.0])
    """
    meta = load_dem_benchmark_metadata(material)
    held = sorted(float(a) for a in meta["held_out"])
    train = sorted(float(a) for a in meta["aspect_ratios"] if float(a) not in held)
    return (
        load_dem_benchmark(material, train, **scaling),
        load_dem_benchmark(material, held, **scaling),
    )
