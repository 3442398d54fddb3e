"""``python -m solver.bench compile [--json] [--stencils ...] [--precisions ...] [--jobs 1,2]``

Cold and warm compile time of the LBM kernels (issue 3 floor: all kernels <= 30 s cold, <= 3 s warm).

Each measurement runs in a fresh Python process with ``NUMBA_CACHE_DIR`` set to a new empty folder
(cold: everything compiles) and then again on the filled folder (warm: everything loads from the
cache). The child compiles, for every stencil x precision, the whole AA step in all the variants a
scene can reach: periodic unforced, periodic forced, with a PSM solid list, and with walls and
pressure faces (the general path), at both AA parities. Times are wall-clock seconds of the child's
work after its imports (Numba and NumPy import time is printed separately).

``--jobs``: the cold compile is timed for each number of processes given. With 2, the precisions are
split between two children started together on one empty cache (each compiles every stencil in its
precision), so the general-path helpers (kernels.py: stencil-generic, one compile per precision)
compile once, not in both children as a split by stencil does; with a single precision the stencils
are split. The figure is the wall-clock
time until both are done, as ``make -j2`` would count it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from solver.bench import PRECISIONS, STENCILS, check_lists, machine, machine_line

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from solver.lbm import Fluid
t_import = time.perf_counter() - t0
stencils, precisions = sys.argv[1].split(","), sys.argv[2].split(",")
t1 = time.perf_counter()
shape = (6, 5, 8)
idx = np.full(shape, -1, np.int32)
idx[2:4, 1:3, 2:6] = np.arange(16, dtype=np.int32).reshape(2, 2, 4)
solid = (idx, np.full(16, 0.5), np.zeros((16, 3)))
W = ("wall", (0.0, 0.0, 0.0))
faces = {"x-": W, "x+": W, "z-": ("pressure", 1.01), "z+": ("pressure", 0.99)}
for st in stencils:
    for pr in precisions:
        for kw in ({}, {"body_force": (0.0, 0.0, 1e-5)}, {"faces": faces}):
            fl = Fluid(shape, stencil=st, collision="TRT", tau=0.7, precision=pr, **kw)
            fl.step(2)
            fl.step(2, solid=solid)
            fl.moments()
print(json.dumps({"import_s": t_import, "compile_s": time.perf_counter() - t1}))
"""


def _child(cache: str, stencils: str, precisions: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CHILD, stencils, precisions], env=env, check=True,
                         capture_output=True, text=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process_s"] = time.perf_counter() - t0
    return res


def split_groups(stencils: list[str], precisions: list[str], jobs: int) -> list[tuple[str, str]]:
    """(stencils, precisions) comma lists for ``jobs`` children: the precisions split when there are
    enough of them (the general path is compiled per precision, whatever the stencil), else the
    stencils."""
    if len(precisions) >= jobs or len(stencils) < 2:
        n = min(jobs, len(precisions))
        return [(",".join(stencils), ",".join(precisions[k::jobs])) for k in range(n)]
    return [(",".join(stencils[k::jobs]), ",".join(precisions)) for k in range(min(jobs, len(stencils)))]


def _cold_split(stencils: list[str], precisions: list[str], jobs: int) -> float:
    """Wall-clock seconds of a cold compile split over ``jobs`` children at once (:func:`split_groups`)."""
    groups = split_groups(stencils, precisions, jobs)
    with tempfile.TemporaryDirectory(prefix="numba_cold_") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", CHILD, st, pr], env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE) for st, pr in groups]
        outs = [p.communicate() for p in procs]
        wall = time.perf_counter() - t0
    for p, (_, err) in zip(procs, outs, strict=True):
        if p.returncode != 0:
            raise RuntimeError(f"compile child failed (exit {p.returncode}):\n{err}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m solver.bench compile", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--stencils", default="D3Q15,D3Q19")
    ap.add_argument("--precisions", default="float32,float64")
    ap.add_argument("--repeat", type=int, default=3, help="warm loads timed (median)")
    ap.add_argument("--jobs", default="1,2", help="comma list: processes of each cold compile timed")
    args = ap.parse_args(argv)
    check_lists(ap, ("--stencils", args.stencils, STENCILS), ("--precisions", args.precisions, PRECISIONS))
    if args.repeat < 1:
        ap.error(f"--repeat={args.repeat}: need at least 1 warm load")
    try:
        jobs = [int(j) for j in args.jobs.split(",")]
    except ValueError:
        jobs = [0]
    if min(jobs) < 1:
        ap.error(f"--jobs={args.jobs!r}: need a comma list of process counts >= 1, e.g. 1,2")
    split = {j: _cold_split(args.stencils.split(","), args.precisions.split(","), j) for j in jobs if j > 1}
    with tempfile.TemporaryDirectory(prefix="numba_cold_") as cache:
        cold = _child(cache, args.stencils, args.precisions)
        warm = sorted((_child(cache, args.stencils, args.precisions) for _ in range(args.repeat)),
                      key=lambda r: r["compile_s"])
    w = warm[len(warm) // 2]
    res = {"bench": "compile", "stencils": args.stencils, "precisions": args.precisions,
           "cold_s": cold["compile_s"], "warm_s": w["compile_s"], "import_s": w["import_s"],
           "cold_s_by_jobs": {str(j): split[j] for j in split},
           "floor_cold_s": 30.0, "floor_warm_s": 3.0}
    if args.json:
        print(json.dumps(res | {"machine": machine()}))
    else:
        print(machine_line())
        print(f"LBM kernels ({args.stencils} x {args.precisions}; plain, forced, PSM, walls + pressure):")
        print(f"  cold {res['cold_s']:.1f} s in one process (floor 30 s: "
              f"{'met' if res['cold_s'] <= 30 else 'NOT met'})")
        for j, t in split.items():
            first = split_groups(args.stencils.split(","), args.precisions.split(","), j)[0]
            how = "precisions" if first[1] != args.precisions else "stencils"
            print(f"  cold {t:.1f} s wall in {j} processes at once, {how} split "
                  f"(floor 30 s: {'met' if t <= 30 else 'NOT met'})")
        print(f"  warm {res['warm_s']:.2f} s (floor 3 s: {'met' if res['warm_s'] <= 3 else 'NOT met'}); "
              f"imports {res['import_s']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
