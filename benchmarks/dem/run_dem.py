"""2D DEM collapses of granular columns with LAMMPS, reduced to depth-averaged profiles.

Runs, for each aspect ratio, one column collapse of polydisperse discs in LAMMPS (the
``lammps`` wheel from PyPI with the ``mpich`` wheel's MPI library: ``pip install
".[dem]"``), on one process and one thread, and writes the profiles to the dataset
that :func:`skgranular.io.dem.load_dem_collapses` reads.

Model (SI units; also in ``benchmarks/dem/README.md``)
------------------------------------------------------
* 2D (``dimension 2``, ``atom_style sphere``, ``fix enforce2d``): discs of diameter
  uniform in [2.0, 3.0] mm (mean 2.5 mm), of glass (2500 kg/m^3) 2.5 mm thick, so
  areal density 6.25 kg/m^2, mass ``6.25 pi r^2`` (mean 3.1e-5 kg) and the moment of
  inertia of a disc, ``m r^2 / 2`` (``set density/disc``, ``fix nve/sphere disc``).
* Contacts (``pair_style granular``): Hooke normal spring ``k_n = 5000 N/m`` (4e4
  m g / d for the mean disc; overlaps under the weight of the column about 1e-3 d)
  with normal damping ``eta_n = gamma_n m_eff``, ``gamma_n = 8000 /s``
  (``damping mass_velocity``: damping ratio 0.22; restitution 0.54 measured for two
  mean discs head on, 0.49 without ``limit_damping``); tangential ``linear_history``,
  ``k_t = 2/7 k_n``, tangential damping 0.5 of the normal one, Coulomb friction
  ``mu = 0.5``; rolling resistance ``rolling sds``, ``k_roll = k_t``, ``gamma_roll =
  0``, ``mu_roll = 0.3`` (it stands for the shape of real grains: with 0.1 a disc
  rolling at 0.7 m/s on the base ran 0.37 m before stopping, with 0.3 it runs
  0.125 m); ``limit_damping`` (no attractive damping force).
* Base (``fix wall/gran`` at y = 0): the same contact with the same friction
  (``mu = 0.5``, rolling ``mu_roll = 0.3``): a flat frictional floor.
* Wall at x = 0, gate at x = l0 and a far wall at x = l0 + 6 h0: the same Hooke normal
  contact with no tangential force (smooth, frictionless).
* Gravity 9.81 m/s^2.  Time step 6.25e-6 s: 1/28 of the contact time of two mean
  discs (``t_c = pi / sqrt(k_n / m_eff - (gamma_n / 2)^2)`` = 1.79e-4 s; 1.77e-4 s
  measured), 800 steps per 5 ms output interval.
* Procedure: discs are placed on a loose lattice in 0 < x < l0 behind the gate, in
  random order of size, and settle under gravity with a viscous drag (``fix viscous``,
  rate 20 /s) until at rest; discs whose centres lie above the target height plus
  1.8 mm are deleted (the top layer is incomplete: this lands h0 near the target);
  the column settles again (drag, then 0.05 s without it).  The settled
  height is ``h0 = (disc area) / (phi l0)`` with ``phi`` the area fraction of discs
  in the middle of the column (0.25 to 0.75 of its top, one diameter from the walls,
  sampled on a 0.05 mm grid), so ``phi = disc area / (h0 l0)``.  At t = 0 the gate is
  removed at once; the run goes on until the deposit is at rest (rms disc speed below
  1e-3 m/s and every disc slower than 1e-2 m/s, on two successive outputs, after
  0.1 s) or 2 s.  Positions, velocities and radii are kept every 5 ms.
* Columns: nominal aspect ratios 0.5, 0.75, 1.0, 1.25, 1.5 (target h0 = 0.08 m) and
  2.0 (target 0.095 m, so that the column holds about 700 discs); l0 = h0 / A.
* Reduction (:func:`skgranular.io.dem.particles_to_profiles`): bins of 5 mm (two mean
  diameters) from the wall to one bin beyond the far wall (always empty), disc areas
  split exactly across bins, ``h = area / (b phi)``, area-weighted ``u``; every 5 ms.

Output: one ``collapse_A<A>.npz`` per column in ``skgranular/datasets/dem/`` (arrays
``t``, ``x``, ``h``, ``u`` in s, m, m, m/s, compressed, the layout
:func:`skgranular.load_profiles` reads) and ``metadata.json`` (h0, l0, phi, number of
discs, parameters, runtime); the particle frames (float32) go to
``benchmarks/dem/runs/`` (not committed).

Usage: ``python benchmarks/dem/run_dem.py [--aspect-ratios 0.5 1.0 ...] [--force]``.
On a terminal a bar on standard error counts the runs, with the time elapsed and an
estimate of the time left (the runs differ in size: taller columns take longer);
``--quiet`` prints nothing but failures.

The benchmark (``--benchmark``)
-------------------------------
The same model and procedure for three materials (:data:`MATERIALS`: ``glass``, the
dataset's discs; ``sand``, friction 0.8 and rolling resistance 0.6; ``beads``, 0.2 and
0.05, with the far wall at l0 + 16 h0) and nine columns, A = 0.5, 0.75, 1, 1.5, 2, 3, 4,
6, 8 (:data:`COLUMN_RULE`: the dataset's target h0, or l0 = 16 mean diameters = 0.04 m
and h0 = A l0 where that column would be narrower: h0 = 0.12, 0.16, 0.24, 0.32 m at A =
3, 4, 6, 8).  The settling and collapse time limits grow with h0 (:func:`time_scale`).
One run per training column (0.5, 1, 2, 4, 8), three per held-out column (0.75, 1.5, 3,
6), seeds from material, A and replica (:func:`benchmark_seed`); material by material
(glass, sand, beads), the first run of every column before the further replicas.
Profiles to ``skgranular/datasets/dem_benchmark/<material>/collapse_A<A>_r<k>.npz`` (the
dataset's layout) and one ``metadata.json`` per material (parameters, rules, and per run
h0, l0, phi, discs, seed, wall times, whether at rest); frames and a copy of each record
to ``benchmarks/dem/runs/benchmark/<material>/``.  Files are written atomically and runs
already on disk are skipped (``--force`` reruns them), so a stopped generation resumes
where it stopped::

    python benchmarks/dem/run_dem.py --benchmark --jobs 2 [--materials glass sand beads]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from skgranular._progress import Progress, terminal_verbose  # noqa: E402
from skgranular.io.dem import _METADATA, DEM_ASPECT_RATIOS, particles_to_profiles  # noqa: E402

PARAMETERS = {
    "diameter_range_m": [2.0e-3, 3.0e-3],
    "areal_density_kg_m2": 6.25,
    "normal_stiffness_N_m": 5.0e3,
    "normal_damping_rate_1_s": 8.0e3,
    "tangential_stiffness_N_m": 2.0 / 7.0 * 5.0e3,
    "tangential_damping_ratio": 0.5,
    "friction_coefficient": 0.5,
    "rolling_stiffness_N_m": 2.0 / 7.0 * 5.0e3,
    "rolling_damping": 0.0,
    "rolling_friction_coefficient": 0.3,
    "base_friction_coefficient": 0.5,
    "base_rolling_friction_coefficient": 0.3,
    "side_walls": "smooth (frictionless) wall at x = 0, gate at x = l0, far wall at l0 + 6 h0",
    "gravity_m_s2": 9.81,
    "timestep_s": 6.25e-6,
    "output_interval_s": 5.0e-3,
    "settling_drag_rate_1_s": 20.0,
    "rest_rms_speed_m_s": 1.0e-3,
    "rest_max_speed_m_s": 1.0e-2,
    "max_time_s": 2.0,
    "bin_width_m": 5.0e-3,
    "lammps_pair_style": "granular: hooke, damping mass_velocity, tangential "
    "linear_history, rolling sds, limit_damping",
}
TARGET_H0 = {a: (0.095 if a >= 2.0 else 0.08) for a in DEM_ASPECT_RATIOS}
#: discs with centres above h_target + TRIM_OFFSET are deleted: the top layer is incomplete,
#: so this lands the settled h0 near its target (measured: h0 = trim height - 1.8 mm)
TRIM_OFFSET = 1.8e-3
DATASET = ROOT / "skgranular" / "datasets" / "dem"
RUNS = Path(__file__).resolve().parent / "runs"

# -- the benchmark (--benchmark): three materials, nine columns, replicas ----------------

#: complete parameter sets; the materials differ only in friction and rolling resistance
#: (discs, stiffness, damping, density, time step and procedure are the dataset's)
MATERIALS = {
    # the dataset's discs, exactly
    "glass": PARAMETERS,
    # angular grains: Coulomb friction 0.8 (rough quartz surfaces, an angle of 38.7 deg),
    # rolling resistance 0.6 (the interlocking of angular grains: a lone disc rolling at
    # 0.7 m/s would stop in about 0.06 m), on a floor of the same contact
    "sand": {
        **PARAMETERS,
        "friction_coefficient": 0.8,
        "rolling_friction_coefficient": 0.6,
        "base_friction_coefficient": 0.8,
        "base_rolling_friction_coefficient": 0.6,
    },
    # smooth round beads: Coulomb friction 0.2 (clean glass beads, 0.1 to 0.25 measured),
    # rolling resistance 0.05 (nearly round: a lone disc rolling at 0.7 m/s on the floor
    # runs about 0.75 m, six times glass's 0.125 m), on a floor of the same contact; the
    # far wall is farther (l0 + 16 h0): at A = 3 lone discs rolled 10 h0 beyond the gate
    "beads": {
        **PARAMETERS,
        "friction_coefficient": 0.2,
        "rolling_friction_coefficient": 0.05,
        "base_friction_coefficient": 0.2,
        "base_rolling_friction_coefficient": 0.05,
        "side_walls": "smooth (frictionless) wall at x = 0, gate at x = l0, far wall at l0 + 16 h0",
    },
}
#: distance of the far wall beyond the gate, in target h0, per material
FAR_WALL_H0 = {"glass": 6.0, "sand": 6.0, "beads": 16.0}
BENCHMARK_ASPECT_RATIOS = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
#: held-out columns get HELD_OUT_REPLICAS runs (seeds), the training columns one
HELD_OUT = (0.75, 1.5, 3.0, 6.0)
HELD_OUT_REPLICAS = 3
#: no column narrower than this many mean diameters
MIN_WIDTH_DIAMETERS = 16
BENCHMARK = ROOT / "skgranular" / "datasets" / "dem_benchmark"
COLUMN_RULE = (
    "target h0 = 0.08 m for A < 2 and 0.095 m for A >= 2 (the dataset's), unless l0 = "
    "h0 / A would be narrower than 16 mean diameters (0.04 m): then l0 = 0.04 m and h0 = "
    "A l0"
)
TIME_RULE = (
    "with s = max(1, target h0 / 0.095 m): settling under drag at most 1.5 s s, after the "
    "trim at most 0.5 s s (each ends earlier once the rms speed is below 2e-4 m/s), then "
    "0.05 s without drag; the collapse runs until at rest or max_time_s sqrt(s)"
)
SEED_RULE = "zlib.crc32 of '<material>/A<A:.2f>/r<replica>' (UTF-8)"


def load_lammps():
    """Import LAMMPS after loading the mpich wheel's libmpi.so.12 into the process."""
    lib = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if not lib.exists():
        raise SystemExit(f"{lib} is missing: pip install mpich (or pip install '.[dem]').")
    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    import lammps

    return lammps


def contact(p: dict, friction: float, rolling: float) -> str:
    """The LAMMPS granular contact model string."""
    roll = f"rolling sds {p['rolling_stiffness_N_m']} {p['rolling_damping']} {rolling}"
    return (
        f"hooke {p['normal_stiffness_N_m']} {p['normal_damping_rate_1_s']} "
        f"damping mass_velocity tangential linear_history {p['tangential_stiffness_N_m']} "
        f"{p['tangential_damping_ratio']} {friction} {roll} limit_damping"
    )


def smooth(p: dict) -> str:
    return (
        f"hooke {p['normal_stiffness_N_m']} {p['normal_damping_rate_1_s']} "
        "damping mass_velocity tangential linear_nohistory 0.0 0.0"
    )


def packing_fraction(x, y, r, width, top, step=5e-5):
    """Area fraction of discs in the middle of the column, sampled on a grid."""
    d = 2 * float(r.mean())
    gx = np.arange(d, width - d, step)
    gy = np.arange(0.25 * top, 0.75 * top, step)
    covered = np.zeros((gy.size, gx.size), bool)
    for xi, yi, ri in zip(x, y, r, strict=True):
        i0, i1 = np.searchsorted(gx, [xi - ri, xi + ri])
        j0, j1 = np.searchsorted(gy, [yi - ri, yi + ri])
        if i0 < i1 and j0 < j1:
            dx = gx[i0:i1][None, :] - xi
            dy = gy[j0:j1][:, None] - yi
            covered[j0:j1, i0:i1] |= dx * dx + dy * dy <= ri * ri
    return float(covered.mean())


def time_scale(h_target: float) -> float:
    """How much longer than the dataset's columns a column of target height ``h_target``
    may settle: ``max(1, h_target / 0.095 m)``, 1 for every column of the dataset.

    The settling limits (1.5 s, then 0.5 s) are multiplied by it (the discs fall from a
    lattice about 1.9 h0 high at the drag's terminal speed, so the fall takes a time
    proportional to h0) and the collapse's limit (``max_time_s``, 2 s) by its square root
    (the collapse's time scale is sqrt(h0 / g)).

    >>> time_scale(0.08), time_scale(0.095), round(time_scale(0.32), 3)
    (1.0, 1.0, 3.368)
    """
    return max(1.0, h_target / max(TARGET_H0.values()))


def run_column(
    lammps,
    aspect_ratio: float,
    seed: int,
    p: dict = PARAMETERS,
    *,
    h_target: float | None = None,
    far_wall_h0: float = 6.0,
    tag: str | None = None,
    runs: Path = RUNS,
) -> dict:
    """One collapse; returns the particle frames and the column's facts.

    By default the dataset's column: target height ``TARGET_H0[aspect_ratio]``, the far
    wall at ``l0 + 6 h0``, the initial packing written to ``runs/init_A<A>.data``.  The
    benchmark passes its own ``h_target``, ``far_wall_h0``, ``tag`` (the name of the
    packing file) and ``runs`` folder.
    """
    if h_target is None:
        h_target = TARGET_H0[aspect_ratio]
    tag = tag or f"A{aspect_ratio:.2f}"
    scale = time_scale(h_target)
    max_time = p["max_time_s"] * math.sqrt(scale)
    l0 = h_target / aspect_ratio
    x_max = l0 + far_wall_h0 * h_target
    rng = np.random.default_rng(seed)
    lo, hi = p["diameter_range_m"]
    mean_area = math.pi / 4 * (hi**3 - lo**3) / (3 * (hi - lo))
    n = int(math.ceil(1.10 * 0.84 * h_target * l0 / mean_area))
    diam = rng.uniform(lo, hi, n)
    pitch = 1.04 * hi
    ncol = int(l0 / pitch)
    k = np.arange(n)
    xs = (k % ncol + 0.5) * pitch + rng.uniform(-0.01, 0.01, n) * pitch
    ys = (k // ncol + 0.5) * pitch
    y_max = float(ys.max()) + 2 * hi
    runs.mkdir(parents=True, exist_ok=True)
    data = runs / f"init_{tag}.data"
    with open(data, "w") as fh:
        fh.write(f"DEM column A={aspect_ratio}\n\n{n} atoms\n1 atom types\n")
        fh.write(f"0 {x_max} xlo xhi\n0 {y_max} ylo yhi\n-0.0015 0.0015 zlo zhi\n\n")
        fh.write("Atoms # sphere\n\n")
        for i in range(n):
            fh.write(f"{i + 1} 1 {diam[i]:.9e} 1000 {xs[i]:.9e} {ys[i]:.9e} 0\n")
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.commands_string(
        f"""units si
dimension 2
atom_style sphere
boundary f fm p
atom_modify map array
comm_modify vel yes
read_data {data}
set group all density/disc {p["areal_density_kg_m2"]}
pair_style granular
pair_coeff * * {contact(p, p["friction_coefficient"], p["rolling_friction_coefficient"])}
neighbor {0.2 * hi} bin
neigh_modify delay 0 every 1 check yes
fix integ all nve/sphere disc
fix grav all gravity {p["gravity_m_s2"]} vector 0 -1 0
fix e2d all enforce2d
fix floor all wall/gran granular {
            contact(p, p["base_friction_coefficient"], p["base_rolling_friction_coefficient"])
        } yplane 0 NULL
fix wall all wall/gran granular {smooth(p)} xplane 0 {x_max}
fix gate all wall/gran granular {smooth(p)} xplane NULL {l0}
timestep {p["timestep_s"]}
thermo 1000
"""
    )
    steps = int(round(p["output_interval_s"] / p["timestep_s"]))

    def speeds():
        """Mass-weighted rms speed and largest speed of the discs."""
        nloc = lmp.extract_global("nlocal")
        v2 = np.sum(lmp.numpy.extract_atom("v")[:nloc, :2] ** 2, 1)
        mass = lmp.numpy.extract_atom("rmass")[:nloc]
        return float(math.sqrt(np.sum(mass * v2) / mass.sum())), float(math.sqrt(v2.max()))

    def settle(drag: bool, max_time: float):
        if drag:
            mass = lmp.numpy.extract_atom("rmass")[: lmp.extract_global("nlocal")]
            gamma = p["settling_drag_rate_1_s"] * float(np.mean(mass))
            lmp.command(f"fix drag all viscous {gamma}")
        t, still = 0.0, False
        while t < max_time - 1e-12:
            # setup again after any change (a fix added, discs deleted): "pre yes"
            lmp.command(f"run {steps * 10} pre {'yes' if t == 0.0 else 'no'} post no")
            t += 10 * p["output_interval_s"]
            if t >= 0.1 and speeds()[0] < 0.2 * p["rest_rms_speed_m_s"]:
                still = True
                break
        if drag:
            lmp.command("unfix drag")
        return t, still

    t0 = time.perf_counter()
    settled = settle(True, 1.5 * scale)
    lmp.command(f"region above block INF INF {h_target + TRIM_OFFSET} INF INF INF")
    lmp.command("delete_atoms region above")
    resettled = settle(True, 0.5 * scale)
    lmp.command(f"run {int(round(0.05 / p['timestep_s']))} pre yes post no")
    t_settle = time.perf_counter() - t0

    def frame():
        nloc = lmp.extract_global("nlocal")
        order = np.argsort(lmp.numpy.extract_atom("id")[:nloc])
        xv = lmp.numpy.extract_atom("x")[:nloc][order]
        vv = lmp.numpy.extract_atom("v")[:nloc][order]
        return xv[:, 0].copy(), xv[:, 1].copy(), vv[:, 0].copy(), vv[:, 1].copy()

    nloc = lmp.extract_global("nlocal")
    order = np.argsort(lmp.numpy.extract_atom("id")[:nloc])
    radius = lmp.numpy.extract_atom("radius")[:nloc][order].copy()
    x, y, vx, vy = frame()
    area = float(np.sum(np.pi * radius**2))
    top = float(np.max(y + radius))
    phi = packing_fraction(x, y, radius, l0, top)
    h0 = area / (phi * l0)
    frames = [(x, y, vx, vy)]
    times = [0.0]
    initial_rms = speeds()[0]
    lmp.command("unfix gate")
    t1 = time.perf_counter()
    quiet = 0
    while times[-1] < max_time - 1e-12:
        lmp.command(f"run {steps} pre {'yes' if len(times) == 1 else 'no'} post no")
        times.append(times[-1] + p["output_interval_s"])
        frames.append(frame())
        rms, fastest = speeds()
        at_rest = rms < p["rest_rms_speed_m_s"] and fastest < p["rest_max_speed_m_s"]
        quiet = quiet + 1 if at_rest else 0
        if times[-1] >= 0.1 and quiet >= 2:
            break
    t_collapse = time.perf_counter() - t1
    n_final = lmp.extract_global("nlocal")
    version = lmp.version()
    lmp.close()
    if n_final != radius.size:
        raise RuntimeError(f"A={aspect_ratio}: {radius.size - n_final} discs were lost.")
    stack = [np.stack([f[i] for f in frames]) for i in range(4)]
    return {
        "aspect_ratio_nominal": aspect_ratio,
        "t": np.asarray(times),
        "x": stack[0],
        "y": stack[1],
        "vx": stack[2],
        "vy": stack[3],
        "radius": radius,
        "h0": h0,
        "l0": l0,
        "x_max": x_max,
        "packing_fraction": phi,
        "surface_height": top,
        "initial_rms_speed": initial_rms,
        "n_discs": int(radius.size),
        "settle_seconds": t_settle,
        "collapse_seconds": t_collapse,
        "seed": seed,
        # for the benchmark's metadata (the dataset's records leave them out)
        "target_h0": h_target,
        "far_wall_h0": far_wall_h0,
        "settle_sim_s": [settled[0], resettled[0]],
        "settled": bool(settled[1] and resettled[1]),
        "max_time_s": max_time,
        "at_rest": bool(quiet >= 2),
        "rms_speed_at_end_m_s": rms,
        "moving_discs_at_end": int(np.sum(np.hypot(stack[2][-1], stack[3][-1]) >= 1e-2)),
        "max_reach_m": float(np.max(stack[0] + radius)),
        "lammps_version": version,
    }


#: what run_column returns beyond the dataset's records (reduce_and_save leaves them out)
BENCHMARK_KEYS = (
    "target_h0",
    "far_wall_h0",
    "settle_sim_s",
    "settled",
    "max_time_s",
    "at_rest",
    "rms_speed_at_end_m_s",
    "moving_discs_at_end",
    "max_reach_m",
    "lammps_version",
)


def run_profiles(run: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin centres, h and u (m, m, m/s) of one run, reduced as the dataset is."""
    b = PARAMETERS["bin_width_m"]
    # one bin beyond the far wall, always empty: load_profiles lays its grid up to the
    # last sample, so every bin inside the box is kept
    n_bins = int(round(run["x_max"] / b)) + 1
    return particles_to_profiles(
        run["x"],
        run["radius"],
        run["vx"],
        bin_width=b,
        packing_fraction=run["packing_fraction"],
        n_bins=n_bins,
    )


def reduce_and_save(run: dict, force: bool) -> dict:
    """Profiles of one run into the dataset; returns its metadata record."""
    b = PARAMETERS["bin_width_m"]
    centres, h, u = run_profiles(run)
    a = run["aspect_ratio_nominal"]
    name = f"collapse_A{a:.2f}.npz"
    path = DATASET / name
    if path.exists() and not force:
        raise SystemExit(f"{path} exists: pass --force to replace it.")
    DATASET.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, t=run["t"], x=centres, h=h, u=u)
    os.replace(tmp, path)
    with open(RUNS / f"particles_A{a:.2f}.npz", "wb") as fh:
        np.savez_compressed(
            fh,
            **{k: np.asarray(run[k], np.float32) for k in ("t", "x", "y", "vx", "vy")},
            radius=run["radius"],
        )
    record = {
        k: v for k, v in run.items() if not isinstance(v, np.ndarray) and k not in BENCHMARK_KEYS
    }
    record.update(
        file=name,
        aspect_ratio=run["h0"] / run["l0"],
        disc_area_m2=float(np.sum(np.pi * run["radius"] ** 2)),
        duration_s=float(run["t"][-1]),
        n_frames=int(run["t"].size),
        bin_width_m=b,
    )
    return record


def benchmark_h0(aspect_ratio: float, p: dict = PARAMETERS) -> float:
    """Target h0 of a benchmark column (:data:`COLUMN_RULE`).

    >>> [round(benchmark_h0(a), 3) for a in (0.5, 2, 3, 4, 6, 8)]
    [0.08, 0.095, 0.12, 0.16, 0.24, 0.32]
    """
    target = 0.095 if aspect_ratio >= 2.0 else 0.08
    width = MIN_WIDTH_DIAMETERS * 0.5 * sum(p["diameter_range_m"])
    return target if target / aspect_ratio >= width else aspect_ratio * width


def benchmark_seed(material: str, aspect_ratio: float, replica: int) -> int:
    """The seed of one benchmark run, from its material, column and replica index.

    >>> benchmark_seed("glass", 3.0, 0) == benchmark_seed("glass", 3, 0) != benchmark_seed(
    ...     "glass", 3.0, 1)
    True
    """
    return zlib.crc32(f"{material}/A{aspect_ratio:.2f}/r{replica}".encode())


def benchmark_runs(materials, aspect_ratios, replicas: int) -> list[tuple[str, float, int]]:
    """(material, A, replica) in the order they are run: material by material (glass,
    sand, beads), in each the first run of every column, then the held-out columns'
    further replicas."""
    out = []
    for m in sorted(materials, key=list(MATERIALS).index):
        out += [(m, a, 0) for a in aspect_ratios]
        out += [(m, a, k) for k in range(1, replicas) for a in aspect_ratios if a in HELD_OUT]
    return out


def _stem(aspect_ratio: float, replica: int) -> str:
    return f"A{aspect_ratio:.2f}_r{replica}"


def _write_atomic(path: Path, write) -> None:
    """``write(fh)`` into ``path`` through a temporary file, then renamed over it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        write(fh)
    os.replace(tmp, path)


def _write_json(path: Path, obj) -> None:
    _write_atomic(path, lambda fh: fh.write((json.dumps(obj, indent=1) + "\n").encode()))


def benchmark_run(task: tuple[str, float, int]) -> dict:
    """One benchmark run (in a worker process): the collapse, its profiles into
    ``datasets/dem_benchmark/<material>/``, its particle frames and record into
    ``runs/benchmark/<material>/``; returns the record (with ``error`` if it failed)."""
    material, a, replica = task
    start = time.perf_counter()
    seed = benchmark_seed(material, a, replica)
    head = {"material": material, "aspect_ratio_nominal": a, "replica": replica, "seed": seed}
    try:
        p = MATERIALS[material]
        runs = RUNS / "benchmark" / material
        run = run_column(
            load_lammps(),
            a,
            seed,
            p,
            h_target=benchmark_h0(a, p),
            far_wall_h0=FAR_WALL_H0[material],
            tag=_stem(a, replica),
            runs=runs,
        )
        b = p["bin_width_m"]
        centres, h, u = run_profiles(run)
        area = float(np.sum(np.pi * run["radius"] ** 2))
        mass = h.sum(axis=1) * b * run["packing_fraction"]
        record = {**head, **{k: v for k, v in run.items() if not isinstance(v, np.ndarray)}}
        record.update(
            split="held_out" if a in HELD_OUT else "train",
            file=f"collapse_{_stem(a, replica)}.npz",
            aspect_ratio=run["h0"] / run["l0"],
            disc_area_m2=area,
            mass_rel_error=float(np.max(np.abs(mass / area - 1))),
            duration_s=float(run["t"][-1]),
            n_frames=int(run["t"].size),
            bin_width_m=b,
        )
        _write_atomic(
            runs / f"particles_{_stem(a, replica)}.npz",
            lambda fh: np.savez_compressed(
                fh,
                **{k: np.asarray(run[k], np.float32) for k in ("t", "x", "y", "vx", "vy")},
                radius=run["radius"],
            ),
        )
        record["wall_seconds"] = time.perf_counter() - start
        # the record beside the frames first, so that a profile never lacks one
        _write_json(runs / f"collapse_{_stem(a, replica)}.json", record)
        _write_atomic(
            BENCHMARK / material / record["file"],
            lambda fh: np.savez_compressed(fh, t=run["t"], x=centres, h=h, u=u),
        )
        return record
    except Exception:  # reported by the parent, which goes on with the other runs
        return {**head, "error": traceback.format_exc()}


def _benchmark_metadata(material: str, replicas: int) -> dict:
    """The material's metadata: its parameters and the records of the runs on disk (from
    ``metadata.json``, or from the record beside the particle frames)."""
    folder = BENCHMARK / material
    path = folder / _METADATA
    old = json.loads(path.read_text())["runs"] if path.exists() else []
    records = {r["file"]: r for r in old if (folder / r["file"]).exists()}
    for npz in sorted(folder.glob("collapse_*.npz")):
        side = RUNS / "benchmark" / material / (npz.stem + ".json")
        if npz.name not in records and side.exists():
            records[npz.name] = json.loads(side.read_text())
        elif npz.name not in records:
            print(f"warning: {npz} has no record; rerun it with --force", file=sys.stderr)
    return {
        "description": f"2D DEM collapses of columns of polydisperse discs ({material}), "
        "reduced to depth-averaged profiles (benchmarks/dem/run_dem.py --benchmark)",
        "material": material,
        "parameters": MATERIALS[material],
        "far_wall_distance_h0": FAR_WALL_H0[material],
        "trim_offset_m": TRIM_OFFSET,
        "aspect_ratios": list(BENCHMARK_ASPECT_RATIOS),
        "held_out": list(HELD_OUT),
        "replicas_held_out": replicas,
        "column_rule": COLUMN_RULE,
        "time_limits": TIME_RULE,
        "seed_rule": SEED_RULE,
        "runs": sorted(records.values(), key=lambda r: (r["aspect_ratio_nominal"], r["replica"])),
    }


def _say(quiet: bool):
    """The log of a run: a line on standard output, none with ``--quiet``."""
    return (lambda message: None) if quiet else (lambda message: print(message, flush=True))


def run_benchmark(
    materials, aspect_ratios, replicas: int, jobs: int, force: bool, quiet: bool = False
) -> int:
    """Every benchmark run not yet on disk (all with ``force``), ``jobs`` at a time;
    returns the number of runs that failed."""
    start = time.perf_counter()
    tasks = benchmark_runs(materials, aspect_ratios, replicas)
    todo = [
        t
        for t in tasks
        if force or not (BENCHMARK / t[0] / f"collapse_{_stem(*t[1:])}.npz").exists()
    ]
    meta = {m: _benchmark_metadata(m, replicas) for m in materials}
    say = _say(quiet)
    say(
        f"{len(tasks)} runs, {len(tasks) - len(todo)} already done, {len(todo)} to run "
        f"on {jobs} worker(s)"
    )
    os.environ["OMP_NUM_THREADS"] = "1"  # one thread per LAMMPS instance
    pool = None
    if jobs > 1 and len(todo) > 1:
        # a fresh interpreter per run: LAMMPS and MPI start clean each time
        pool = multiprocessing.get_context("spawn").Pool(jobs, maxtasksperchild=1)
        results = pool.imap_unordered(benchmark_run, todo, chunksize=1)
    else:
        results = map(benchmark_run, todo)
    failed = 0
    progress = Progress(len(todo), "DEM benchmark", verbose=terminal_verbose(quiet), unit="run")
    for done, rec in enumerate(results, 1):
        name = f"{rec['material']} A={rec['aspect_ratio_nominal']:g} r{rec['replica']}"
        label = f"[{done}/{len(todo)}] {name} (seed {rec['seed']})"
        progress.update(what=name)
        if "error" in rec:
            failed += 1
            progress.write(f"{label}: FAILED\n{rec['error']}", _say(False))
            continue
        m = meta[rec["material"]]
        m["runs"] = [r for r in m["runs"] if r["file"] != rec["file"]] + [rec]
        m["runs"].sort(key=lambda r: (r["aspect_ratio_nominal"], r["replica"]))
        m["lammps_version"] = rec["lammps_version"]
        _write_json(BENCHMARK / rec["material"] / _METADATA, m)
        progress.write(
            f"{label}: {rec['n_discs']} discs, h0={rec['h0']:.4f} m, l0={rec['l0']:.4f} m, "
            f"phi={rec['packing_fraction']:.3f}, to t={rec['duration_s']:.3f} s "
            f"({'at rest' if rec['at_rest'] else 'NOT at rest'}), reach "
            f"{rec['max_reach_m']:.3f} of {rec['x_max']:.3f} m; settle "
            f"{rec['settle_seconds']:.0f} s, collapse {rec['collapse_seconds']:.0f} s, "
            f"wall {rec['wall_seconds']:.0f} s; elapsed {time.perf_counter() - start:.0f} s",
            say,
        )
    progress.close()
    if pool is not None:
        pool.close()
        pool.join()
    total = time.perf_counter() - start
    say(f"total wall time {total:.0f} s ({total / 3600:.2f} h), {failed} failed")
    return failed


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--aspect-ratios",
        type=float,
        nargs="+",
        help="columns to run (default: all of the dataset, or of the benchmark)",
    )
    parser.add_argument("--seed", type=int, default=13, help="first seed of the dataset")
    parser.add_argument("--force", action="store_true", help="replace existing files")
    bench = parser.add_argument_group("benchmark")
    bench.add_argument(
        "--benchmark",
        action="store_true",
        help="the benchmark: materials x 9 columns, replicas of the held-out ones, into "
        "skgranular/datasets/dem_benchmark/<material>/ (runs already there are skipped)",
    )
    bench.add_argument("--materials", nargs="+", choices=list(MATERIALS), default=list(MATERIALS))
    bench.add_argument(
        "--replicas",
        type=int,
        default=HELD_OUT_REPLICAS,
        help="runs per held-out column (default %(default)s)",
    )
    bench.add_argument("--jobs", type=int, default=1, help="worker processes, one core each")
    parser.add_argument(
        "--quiet", action="store_true", help="print nothing but failures (no progress bar)"
    )
    args = parser.parse_args(argv)
    if args.benchmark:
        aspect_ratios = args.aspect_ratios or list(BENCHMARK_ASPECT_RATIOS)
        bad = sorted(set(aspect_ratios) - set(BENCHMARK_ASPECT_RATIOS))
        if bad:
            raise SystemExit(f"--aspect-ratios: {bad} not in {list(BENCHMARK_ASPECT_RATIOS)}.")
        if args.jobs < 1 or args.replicas < 1:
            raise SystemExit("--jobs and --replicas must be at least 1.")
        failed = run_benchmark(
            args.materials, aspect_ratios, args.replicas, args.jobs, args.force, args.quiet
        )
        raise SystemExit(1 if failed else 0)
    args.aspect_ratios = args.aspect_ratios or list(DEM_ASPECT_RATIOS)
    lammps = load_lammps()
    meta_path = DATASET / _METADATA
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"columns": []}
    meta["parameters"] = PARAMETERS
    meta["lammps_version"] = lammps.lammps(cmdargs=["-log", "none", "-screen", "none"]).version()
    for a in args.aspect_ratios:
        if a not in TARGET_H0:
            raise SystemExit(f"--aspect-ratios: {a} is not one of {sorted(TARGET_H0)}.")
    n = len(args.aspect_ratios)
    progress = Progress(n, "DEM dataset", verbose=terminal_verbose(args.quiet), unit="column")
    for i, a in enumerate(args.aspect_ratios):
        run = run_column(lammps, a, args.seed + i)
        record = reduce_and_save(run, args.force)
        meta["columns"] = [c for c in meta["columns"] if c["aspect_ratio_nominal"] != a]
        meta["columns"].append(record)
        meta["columns"].sort(key=lambda c: c["aspect_ratio_nominal"])
        DATASET.mkdir(parents=True, exist_ok=True)
        meta_path.write_text(json.dumps(meta, indent=1) + "\n")
        progress.update(what=f"A={a:g}")
        progress.write(
            f"A={a:g}: {record['n_discs']} discs, h0={record['h0']:.4f} m, l0={record['l0']:.4f} "
            f"m, A={record['aspect_ratio']:.3f}, phi={record['packing_fraction']:.3f}, "
            f"{record['n_frames']} frames to t={record['duration_s']:.3f} s; settle "
            f"{record['settle_seconds']:.0f} s, collapse {record['collapse_seconds']:.0f} s",
            _say(args.quiet),
        )
    progress.close()


if __name__ == "__main__":
    main()
