"""``python -m solver.bench dem [--json] [--threads 2] [--particles 3000] [--steps N] [--repeat 3]``

Times DEM steps on a dense settled bed of spheres (d = 1 cm, 2700 kg/m³, 10 cm square box with walls,
Hooke contact with tangential history, e = 0.3, f = 0.5, the parameters of the LIGGGHTS peer input
/work/shared/peers/liggghts_pack.in: kn from its Hertz-derived Hooke stiffness for Y = 5 MPa, ν = 0.45,
characteristic velocity 1 m/s; dt = 2e-5 s). The bed is packed first (cached in
``$XDG_CACHE_HOME/sandboil/``) and the timing starts from the settled state. Prints particles, steps,
particle_steps_per_s (median of the repeats), neighbour_rebuild_fraction, threads.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

from solver.bench import machine, machine_line, stream

BOX = 0.1
DIAMETER = 0.01
DENSITY = 2700.0
DT = 2e-5


def liggghts_hooke_kn(young=5e6, poisson=0.45, radius=0.005, density=DENSITY, v_char=1.0) -> float:
    """LIGGGHTS ``model hooke`` stiffness: kn = 16/15 sqrt(R*) Y* (15 m* v_c² / (16 sqrt(R*) Y*))^(1/5)."""
    r_eff = radius / 2
    y_eff = young / (2 * (1 - poisson**2))
    m_eff = density * 4 / 3 * math.pi * radius**3 / 2
    return (
        16 / 15 * math.sqrt(r_eff) * y_eff * (15 * m_eff * v_char**2 / (16 * math.sqrt(r_eff) * y_eff)) ** 0.2
    )


def _laws():
    from solver.dem import ContactLaw

    kn = liggghts_hooke_kn()
    return ContactLaw(kn=kn, restitution=0.3, friction=0.5), ContactLaw(
        kn=2 * kn, restitution=0.3, friction=0.5
    )


def settled_bed(n: int) -> dict:
    """Positions and radii of a packed bed of ``n`` spheres (packed once, then cached)."""
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "sandboil"
    path = cache / f"dem_bench_bed_{n}.npz"
    if path.exists():
        return dict(np.load(path))
    from solver.dem.pack import pack_bed

    law_pp, law_pw = _laws()
    height = max(0.3, 3.0 * n * DIAMETER**3 / BOX**2)
    res = pack_bed(
        n,
        DIAMETER,
        DENSITY,
        [0, 0, 0],
        [BOX, BOX, height],
        [False] * 3,
        0.0,
        [0, 0, -9.81],
        law_pp,
        law_pw,
        seed=1,
        ke_per_particle_threshold_J=1e-8,
        max_speed_threshold_m_s=2e-2,
        dt=DT,
        max_time_s=20.0,
    )
    cache.mkdir(parents=True, exist_ok=True)
    data = dict(position=res.position, radius=res.radius, box_hi=res.box_hi, pack_wall_time_s=res.wall_time_s)
    np.savez(path, **data)
    return data


def run_liggghts(input_file: str = "/work/shared/peers/liggghts_pack.in") -> dict:
    """Run the LIGGGHTS peer deposition; rate from its thermo rows of the settled phase (step >= 15000)."""
    import shutil
    import subprocess
    import tempfile

    exe = shutil.which("liggghts")
    if exe is None:
        raise FileNotFoundError("liggghts is not installed (Debian package liggghts)")
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(
            [exe, "-in", input_file], cwd=tmp, capture_output=True, text=True, check=True
        ).stdout
    rows = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and all(
            p.replace(".", "").replace("e", "").replace("-", "").replace("+", "").isdigit() for p in parts
        ):
            rows.append([float(p) for p in parts])
    rows = [r for r in rows if 15000 <= r[0] <= 20000]
    if len(rows) < 2:
        raise RuntimeError("could not find LIGGGHTS thermo rows for steps 15000..20000")
    (s0, _n0, _, c0), (s1, n1, _, c1) = rows[0], rows[-1]
    return {
        "bench": "dem_liggghts",
        "particles": int(n1),
        "steps": int(s1 - s0),
        "particle_steps_per_s": n1 * (s1 - s0) / (c1 - c0),
        "threads": 1,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m solver.bench dem", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--particles", type=int, default=3000)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--liggghts", action="store_true", help="also run the LIGGGHTS peer and print the ratio")
    args = ap.parse_args(argv)
    if min(args.threads, args.particles, args.steps, args.repeat) < 1:
        ap.error("--threads, --particles, --steps and --repeat must be >= 1")

    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    from solver.dem import DEM, Box, Particles

    bed = settled_bed(args.particles)
    law_pp, law_pw = _laws()
    p = Particles(position=bed["position"], radius=bed["radius"], density=DENSITY)
    dem = DEM(p, Box(lo=[0, 0, 0], hi=bed["box_hi"]), law_pp, law_pw, gravity=(0, 0, -9.81), dt=DT)
    dem.step(200)  # compile and let the unloaded bed take up its weight
    rates = []
    r0, s0 = dem.rebuilds, dem.steps_done
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        dem.step(args.steps)
        rates.append(dem.n * args.steps / (time.perf_counter() - t0))
    out = {
        "bench": "dem",
        "particles": dem.n,
        "steps": args.steps,
        "repeat": args.repeat,
        "particle_steps_per_s": statistics.median(rates),
        "particle_steps_per_s_all": rates,
        "neighbour_rebuild_fraction": (dem.rebuilds - r0) / (dem.steps_done - s0),
        "pairs_per_particle": dem.pair_count / dem.n,
        "contacts_per_particle": len(dem.contacts()["i"]) / dem.n,
        "max_speed_m_s": dem.max_speed(),
        "threads": numba.get_num_threads(),
        "dt_s": DT,
        # the machine's memory bandwidth in the same run (STREAM-like in-place update, 64 MiB arrays:
        # a figure of the machine's phase, against which to read the rate; the DEM step is bound by its
        # arithmetic and the contact list, not by streaming memory)
        "bandwidth_gbs": round(stream.measure_all(args.threads, mib=64, repeat=3)["update_gbs"], 1),
    }
    results = [out]
    if args.liggghts:
        peer = run_liggghts()
        peer["ratio_ours_over_liggghts"] = out["particle_steps_per_s"] / peer["particle_steps_per_s"]
        results.append(peer)
    if not args.json:
        print(machine_line())
    for res in results:
        if args.json:
            print(json.dumps(res | {"machine": machine()}))
        else:
            for k, v in res.items():
                print(f"{k:28s} {v}")
    return 0
