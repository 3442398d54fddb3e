"""``python -m solver.warmup [--column COLUMN.yaml] [--jobs N]`` — compile and cache every Numba kernel once.

Parallel Snakemake jobs that find a cold Numba cache all compile at once and race to write it; the
``warmup`` rule runs this first. It runs a tiny coupled scene (two spheres in a periodic column with
bottom and top pressure faces, plus a wall-bounded variant) for a few steps with the numerics of the
sweep (stencil, collision, precision, PSM weighting, solid-fraction estimate), which compiles the
LBM, PSM, solid-fraction, force and DEM kernels the sweep will use.

With ``--jobs 2`` (the rule's ``threads: 2``) the compile is split in two processes first: a child
compiles the LBM kernels (:func:`warm_lbm`) while this process compiles the particle side -- DEM,
solid fraction, force sum (:func:`warm_particles`); the two write disjoint cache files. The tiny
scenes then run as before and load everything from the cache (they compile whatever the split
missed). Measured on the 2-core machine (session 9, fresh Numba cache, D3Q19 float32 TRT): the LBM
child 20.7 s, the particle side 25.3 s (31.9 s before the neighbour list's build went serial), so
``--jobs 2`` takes 25-26 s (33-35 s before); see the README for the whole sweep.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from solver.config import Scene, validate

LAW = {"kn_n_m": 1.0e4, "kt_n_m": 2.86e3, "restitution": 0.5, "friction": 0.5}


def tiny_scene(numerics: dict, lateral: str = "periodic") -> Scene:
    d, dx = 0.01, 0.01 / 6
    face = {"kind": lateral}
    numerics = {**numerics, "cells_per_diameter": 6, "dx_m": None, "dt_s": None, "tau": None}
    scene = {
        "name": "warmup",
        "domain": {
            "size_m": [18 * dx, 18 * dx, 18 * dx],
            "faces": {"x_min": face, "x_max": face, "y_min": face, "y_max": face,
                      "z_min": {"kind": "pressure", "pressure_pa": 1.0},
                      "z_max": {"kind": "pressure", "pressure_pa": 0.0}},
            "particle_box_lo_m": [0.0, 0.0, 2 * dx],
            "particle_box_hi_m": [18 * dx, 18 * dx, 16 * dx],
        },
        "fluid": {"density_kg_m3": 1000.0, "viscosity_m2_s": 1e-3},
        "gravity_m_s2": [0.0, 0.0, -9.81],
        "particles": {"spheres": [
            {"centre_m": [9 * dx, 9 * dx, 2 * dx + d / 2], "diameter_m": d, "density_kg_m3": 2700.0},
            {"centre_m": [9 * dx, 9 * dx, 2 * dx + 1.5 * d + dx], "diameter_m": d, "density_kg_m3": 2700.0},
        ]},
        "contact": {"particle_particle": LAW, "particle_wall": LAW},
        "numerics": numerics,
        "run": {"duration_s": 1.0, "output_interval_s": 1.0},
    }
    sc = validate(Scene, scene)
    from solver.units import derive_numerics

    dt = derive_numerics(sc).dt_s
    sc.run.duration_s = 3 * dt
    sc.run.output_interval_s = 3 * dt
    return sc


LATERALS = ("periodic", "wall")


def warm_lbm(numerics: dict) -> None:
    """Compile the LBM kernels of the tiny scenes alone: the fluid as ``run_scene`` builds it, stepped
    (both AA parities) with and without a solid list of the mapper's types, its moments and state."""
    from solver.coupling.run import build_fluid
    from solver.units import derive_numerics

    for lateral in LATERALS:
        sc = tiny_scene(numerics, lateral)
        num = derive_numerics(sc)
        fl = build_fluid(sc, num, num.units)
        index = np.full(fl.shape, -1, np.int32)
        cells = index[2:4, 2:4, 2:6]
        m = cells.size
        cells[...] = np.arange(m, dtype=np.int32).reshape(cells.shape)
        exchange = np.zeros((2 * m, 3))[:m]  # a leading slice of a larger buffer, as CoupledStep passes it
        fl.step(2, solid=(index, np.full(m, 0.5), np.zeros((m, 3)), exchange), check=False)
        fl.step(2)
        fl.moments()
        fl.check_state()
        fl.check_state(solid=(index, np.full(m, 0.5)))
        fl.populations()


def warm_particles(numerics: dict, tmp: Path) -> None:
    """Compile the particle side of the tiny scenes alone: DEM steps, the solid-fraction map, the
    per-particle sum of the entries' loads -- one coupled step without its LBM part (which forms u_s
    and the entries' loads itself: solver.coupling.step)."""
    from solver.coupling.forces import entry_loads
    from solver.coupling.run import build

    for lateral in LATERALS:
        sc = tiny_scene(numerics, lateral)
        _, units, coupled, particles = build(sc, tmp / f"warm_particles_{lateral}.nc")
        part6 = coupled.field.bodies[-1]  # the entries' loads as the LBM step fills them (none ran)
        part6[...] = 0.0
        f, t = entry_loads(coupled.solid, part6)
        particles.step(coupled.dem_substeps, external_force=units.to_physical(f, "force"),
                       external_torque=units.to_physical(t, "torque"))
        coupled._refresh()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m solver.warmup", description=__doc__.splitlines()[0])
    ap.add_argument("--column", help="resolved column YAML of a sweep (its numerics are warmed)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="processes for the first, split compile (2: LBM in a child, particles here)")
    ap.add_argument("--part", choices=("lbm",), help=argparse.SUPPRESS)  # the child of --jobs 2
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs={args.jobs}: need at least 1 process")
    from solver.coupling.run import run_scene

    numerics = {"stencil": "D3Q19", "collision": "TRT", "precision": "float32"}
    if args.column:
        try:
            numerics = yaml.safe_load(Path(args.column).read_text())["column"]["numerics"]
        except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
            ap.error(f"--column {args.column!r}: cannot read the sweep's column.numerics ({exc!r}); pass "
                     "the resolved column YAML the Snakefile writes (results/config/column.yaml)")
    numerics = {k: v for k, v in numerics.items() if k not in ("limits",)}
    if args.part == "lbm":
        warm_lbm(numerics)
        return 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        if args.jobs >= 2:
            cmd = [sys.executable, "-m", "solver.warmup", "--part", "lbm"]
            if args.column:
                cmd += ["--column", args.column]
            # one Numba thread each: the two processes share the cores
            env = dict(os.environ, NUMBA_NUM_THREADS="1")
            child = subprocess.Popen(cmd, env=env)
            try:
                warm_particles(numerics, Path(tmp))
            finally:
                rc = child.wait()
            if rc != 0:
                print(f"warmup: the LBM compile child failed (exit {rc}); see its messages above",
                      file=sys.stderr)
                return rc
            print(f"split compile (LBM child || particles) done in {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr)
        for lateral in LATERALS:
            run_scene(tiny_scene(numerics, lateral), Path(tmp) / f"warm_{lateral}.nc")
    print(f"numba kernels compiled and cached in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
