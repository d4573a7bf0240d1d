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
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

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


def run_column(lammps, aspect_ratio: float, seed: int, p: dict = PARAMETERS) -> dict:
    """One collapse; returns the particle frames and the column's facts."""
    h_target = TARGET_H0[aspect_ratio]
    l0 = h_target / aspect_ratio
    x_max = l0 + 6 * h_target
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
    RUNS.mkdir(parents=True, exist_ok=True)
    data = RUNS / f"init_A{aspect_ratio:.2f}.data"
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
        t = 0.0
        while t < max_time:
            # setup again after any change (a fix added, discs deleted): "pre yes"
            lmp.command(f"run {steps * 10} pre {'yes' if t == 0.0 else 'no'} post no")
            t += 10 * p["output_interval_s"]
            if t >= 0.1 and speeds()[0] < 0.2 * p["rest_rms_speed_m_s"]:
                break
        if drag:
            lmp.command("unfix drag")
        return t

    t0 = time.perf_counter()
    settle(True, 1.5)
    lmp.command(f"region above block INF INF {h_target + TRIM_OFFSET} INF INF INF")
    lmp.command("delete_atoms region above")
    settle(True, 0.5)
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
    while times[-1] < p["max_time_s"] - 1e-12:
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
    }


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
    record = {k: v for k, v in run.items() if not isinstance(v, np.ndarray)}
    record.update(
        file=name,
        aspect_ratio=run["h0"] / run["l0"],
        disc_area_m2=float(np.sum(np.pi * run["radius"] ** 2)),
        duration_s=float(run["t"][-1]),
        n_frames=int(run["t"].size),
        bin_width_m=b,
    )
    return record


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--aspect-ratios", type=float, nargs="+", default=list(DEM_ASPECT_RATIOS))
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("--force", action="store_true", help="replace existing files")
    args = parser.parse_args(argv)
    lammps = load_lammps()
    meta_path = DATASET / _METADATA
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"columns": []}
    meta["parameters"] = PARAMETERS
    meta["lammps_version"] = lammps.lammps(cmdargs=["-log", "none", "-screen", "none"]).version()
    for i, a in enumerate(args.aspect_ratios):
        if a not in TARGET_H0:
            raise SystemExit(f"--aspect-ratios: {a} is not one of {sorted(TARGET_H0)}.")
        run = run_column(lammps, a, args.seed + i)
        record = reduce_and_save(run, args.force)
        meta["columns"] = [c for c in meta["columns"] if c["aspect_ratio_nominal"] != a]
        meta["columns"].append(record)
        meta["columns"].sort(key=lambda c: c["aspect_ratio_nominal"])
        DATASET.mkdir(parents=True, exist_ok=True)
        meta_path.write_text(json.dumps(meta, indent=1) + "\n")
        print(
            f"A={a:g}: {record['n_discs']} discs, h0={record['h0']:.4f} m, l0={record['l0']:.4f} "
            f"m, A={record['aspect_ratio']:.3f}, phi={record['packing_fraction']:.3f}, "
            f"{record['n_frames']} frames to t={record['duration_s']:.3f} s; settle "
            f"{record['settle_seconds']:.0f} s, collapse {record['collapse_seconds']:.0f} s",
            flush=True,
        )


if __name__ == "__main__":
    main()
