"""``python -m solver.bench coupled [--json] [--threads 2] [--cells-per-side 60] [--steps 20] [--repeat 3]``

Times one coupled LBM-PSM-DEM step on a packed bed at porosity 0.40 with ~8 cells per diameter and
prints its split (LBM collide-stream with PSM, phi mapping, force sum, DEM substeps) and
``coupled_over_plain`` = coupled step time / plain LBM step time (no solid) on the same grid.

The bed: 1 cm spheres (2700 kg/m^3) on a face-centred cubic lattice expanded to solid fraction 0.60
(lattice constant 12 cells, d = 7.9 cells) and jittered by +-2% of d (deterministic seed), in a box
periodic on every axis, water with the viscosity scaled to tau = 0.6 (TRT, float32), an upward body
force driving seepage, the time step of the seepage scene (dt = 1.457e-4 s, 4 DEM substeps per LBM
step) -- the numbers of config/scenes/seepage_column.yaml. Medians (and minima, ``*_min_s``) over
``--repeat`` blocks of ``--steps`` steps, after a warm-up step (JIT). The memory bandwidth is measured
in the same run (``bandwidth_gbs``: solver.bench.stream's in-place update on the lattice's footprint, as
solver.bench.lbm does), with the plain step's share of it (``plain_roofline_fraction``). Time quoted on a
shared machine is for comparison only; final figures must be measured on a quiet one.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from solver.bench import machine, machine_line, stream

D = 0.01
FCC_CELLS = 12  # lattice constant in cells
SOLID_FRACTION = 0.60


def bed_scene(cells_per_side: int = 60, seed: int = 0, remap_cells: float = 0.0) -> dict:
    """The benchmark scene (dict): FCC spheres at solid fraction 0.6, periodic box."""
    n_cells = max(1, round(cells_per_side / FCC_CELLS))
    a_m = D * (4 * np.pi / 6 / SOLID_FRACTION) ** (1 / 3)  # FCC lattice constant, m
    dx = a_m / FCC_CELLS
    L = n_cells * a_m
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25
    g = np.stack(np.meshgrid(*[np.arange(n_cells)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    pos = ((g + basis[None]) * a_m).reshape(-1, 3)
    pos += np.random.default_rng(seed).uniform(-0.02 * D, 0.02 * D, pos.shape)
    law = {"kn_n_m": 1.0e4, "kt_n_m": 2.86e3, "restitution": 0.3, "friction": 0.5}
    per = {"kind": "periodic"}
    return {
        "name": "bench_coupled_bed",
        "domain": {
            "size_m": [L, L, L],
            "faces": {f"{ax}_{s}": dict(per) for ax in "xyz" for s in ("min", "max")},
        },
        "fluid": {"density_kg_m3": 1000.0, "viscosity_m2_s": 1e-6, "body_acceleration_m_s2": [0.0, 0.0, 0.5]},
        "gravity_m_s2": [0.0, 0.0, 0.0],
        "particles": {
            "spheres": [{"centre_m": p.tolist(), "diameter_m": D, "density_kg_m3": 2700.0} for p in pos]
        },
        "contact": {"particle_particle": law, "particle_wall": law},
        "numerics": {
            "dx_m": dx,
            "collision": "TRT",
            "precision": "float32",
            "dt_s": 1.457e-4,
            "viscosity_scaling": "to_tau",
            "tau_target": 0.6,
            "velocity_scale_m_s": 0.05,
            "remap_displacement_cells": remap_cells,
        },
        "run": {"duration_s": 1.0, "output_interval_s": 0.1},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m solver.bench coupled", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cells-per-side", type=int, default=60)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--remap-cells", type=float, default=0.0,
                    help="numerics.remap_displacement_cells: re-map phi only after this displacement "
                    "(cells); 0 = every step")
    args = ap.parse_args(argv)
    if round(args.cells_per_side / FCC_CELLS) < 2:
        ap.error(f"--cells-per-side={args.cells_per_side}: need >= 18 (at least two FCC cells of "
                 f"{FCC_CELLS} lattice cells: the periodic box must exceed twice the contact range)")
    if args.steps < 1 or args.repeat < 1 or args.threads < 1:
        ap.error("--steps, --repeat and --threads must be >= 1")
    if not 0.0 <= args.remap_cells <= 0.1:
        ap.error(f"--remap-cells={args.remap_cells}: must lie in [0, 0.1] cells "
                 "(numerics.remap_displacement_cells)")
    import numba

    numba.set_num_threads(max(1, min(args.threads, numba.config.NUMBA_NUM_THREADS)))
    from solver.config import Scene, validate
    from solver.coupling.run import build

    scene = validate(Scene, bed_scene(args.cells_per_side, remap_cells=args.remap_cells))
    num, units, coupled, particles = build(scene)
    porosity = 1.0 - coupled.solid.phi.sum() / np.prod(num.grid_shape)
    coupled.step()  # JIT warm-up
    coupled.fluid.step(1)
    plain, total, split = [], [], {k: [] for k in coupled.timings}
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        coupled.fluid.step(args.steps)
        plain.append((time.perf_counter() - t0) / args.steps)
        for k in coupled.timings:
            coupled.timings[k] = 0.0
        coupled.timed = True
        t0 = time.perf_counter()
        for _ in range(args.steps):
            coupled.step()
        total.append((time.perf_counter() - t0) / args.steps)
        coupled.timed = False
        for k, v in coupled.timings.items():
            split[k].append(v / args.steps)
    res = {
        "bench": "coupled",
        "grid": list(num.grid_shape),
        "cells": int(np.prod(num.grid_shape)),
        "particles": int(particles.n),
        "cells_per_diameter": round(D / num.dx_m, 3),
        "porosity_phi": round(float(porosity), 4),
        "solid_slots": coupled.solid.n_slots,
        "dem_substeps": num.dem_substeps,
        "remap_displacement_cells": args.remap_cells,
        "threads": numba.get_num_threads(),
        "plain_lbm_step_s": statistics.median(plain),
        "coupled_step_s": statistics.median(total),
        **{f"{k}_s": statistics.median(v) for k, v in split.items()},
        # minima over the blocks: the least disturbed figure on a loaded machine
        "plain_lbm_step_min_s": min(plain),
        "coupled_step_min_s": min(total),
        **{f"{k}_min_s": min(v) for k, v in split.items()},
    }
    res["coupled_over_plain"] = res["coupled_step_s"] / res["plain_lbm_step_s"]
    res["coupled_over_plain_min"] = res["coupled_step_min_s"] / res["plain_lbm_step_min_s"]
    res["map_forces_over_plain_min"] = (res["map_min_s"] + res["forces_min_s"]) / res["plain_lbm_step_min_s"]
    res["plain_mlups"] = res["cells"] / res["plain_lbm_step_s"] / 1e6
    # the machine's memory bandwidth in the same run, on the lattice's footprint (as solver.bench.lbm:
    # the in-place update's traffic), and the plain step against it (every population read and written)
    footprint = coupled.fluid.state_bytes
    res["bandwidth_gbs"] = round(stream.measure_all(args.threads, mib=max(16, footprint // 2 // 2**20),
                                                    repeat=3)["update_gbs"], 1)
    plain_gbs = 2 * footprint / res["plain_lbm_step_s"] / 1e9
    res["plain_roofline_fraction"] = round(plain_gbs / res["bandwidth_gbs"], 3)
    if args.json:
        print(json.dumps(res | {"machine": machine()}))
    else:
        print(machine_line())
        print(
            f"coupled step on a packed bed: grid {res['grid']}, {res['particles']} particles, "
            f"{res['cells_per_diameter']} cells/d, porosity {res['porosity_phi']}, {res['threads']} threads"
        )
        for k in ("lbm", "map", "forces", "dem"):
            v = res[f"{k}_s"]
            share = v / res["coupled_step_s"]
            print(f"  {k:<8} {v * 1e3:9.3f} ms  ({share:.0%})  min {res[f'{k}_min_s'] * 1e3:.3f} ms")
        print(f"  coupled  {res['coupled_step_s'] * 1e3:9.3f} ms per step")
        print(
            f"  plain LBM {res['plain_lbm_step_s'] * 1e3:8.3f} ms per step ({res['plain_mlups']:.1f} MLUPS, "
            f"{100 * res['plain_roofline_fraction']:.0f}% of the {res['bandwidth_gbs']} GB/s measured now)"
        )
        mins = res["coupled_over_plain_min"], res["map_forces_over_plain_min"]
        print(f"  coupled_over_plain = {res['coupled_over_plain']:.3f} (minima: {mins[0]:.3f}; "
              f"map + forces over plain {mins[1]:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
