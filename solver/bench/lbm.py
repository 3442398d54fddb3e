"""``python -m solver.bench lbm [--json] [--size 200] [--repeat 3] [--threads 2]``: LBM step speed.

Periodic box of size^3 cells, D3Q19 and D3Q15, float32 and float64, plain and with a PSM field on
30% of the cells, phi in (0, 1], in two layouts (``--layouts``): sphere-like blobs scattered through
the box, and a slab at the bottom (a bed under fluid, as in the seepage column). Prints million
lattice updates per second (median of ``repeat`` runs), the bytes moved per cell update (in-place
AA: read + write every population once, no write-allocate; plus, with PSM, the PSM slots -- B, slot
cell, u_s read, the exchange written, per solid cell; the plane buffers they pass through stay in
cache), the memory bandwidth of a STREAM-like in-place update kernel measured in the same run on the
same footprint (solver.bench.stream), and the roofline fraction = MLUPS * bytes / bandwidth.

The cases of one stencil x precision run interleaved on one lattice (:func:`run_group`: round after
round, each case once a round), and each PSM case prints ``PSM/plain``, the median over the rounds of
the ratio within a round (``psm_over_plain`` in ``--json``; the issue 3 floor is >= 0.75).

``--lbmpy PYTHON`` runs the peer lbmpy D3Q19 SRT kernels (in-place AA and two-lattice pull,
/work/shared/peers/lbmpy_bench.py; a Python with lbmpy 2.0 installed) right before the D3Q19
cases of each precision, at the same size, precision and thread count, and prints the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time

import numba
import numpy as np

from solver.bench import PRECISIONS, STENCILS, check_lists, cpuinfo_field, machine, machine_line, stream
from solver.lbm import Fluid, Solid

LAYOUTS = ("blobs", "slab")
PSM_FLOOR = 0.75  # issue 3: the PSM step at >= 75 % of the plain rate


def psm_field(shape, fraction=0.3, period=10.0, seed=0, layout="blobs"):
    """Solid on ``fraction`` of the cells: index, phi, u_s, exchange.

    ``layout`` "blobs": blobs of period 10 cells scattered through the whole box (every row of 8 cells
    meets one: the worst case for the kernel's 8-cell chunks); "slab": the cells with
    z < fraction nz (a bed at the bottom of a seepage column, fluid above it). phi in (0, 1] from the
    same blob function in both."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout={layout!r} unknown; use one of {LAYOUTS}")
    x, y, z = (np.arange(n, dtype=np.float32) for n in shape)
    g = (np.sin(2 * np.pi * x / period)[:, None, None] * np.sin(2 * np.pi * y / period)[None, :, None]
         * np.sin(2 * np.pi * z / period)[None, None, :])
    if layout == "slab":
        g = (g + 1.0) * (z < fraction * shape[2])[None, None, :]  # > 0 exactly in the slab
        thr = np.float32(0.0)
    else:
        thr = np.quantile(g[:: max(1, shape[0] // 50)], 1.0 - fraction)
    mask = g > thr
    index = np.full(shape, -1, dtype=np.int32)
    m = int(mask.sum())
    index[mask] = np.arange(m, dtype=np.int32)
    phi = np.clip((g[mask] - thr) / (g.max() - thr) * 2.0, 0.05, 1.0).astype(np.float64)
    rng = np.random.default_rng(seed)
    u_s = 0.01 * rng.standard_normal((m, 3))
    return index, phi, u_s, np.zeros((m, 3))


PEER_SCRIPT = "/work/shared/peers/lbmpy_bench.py"


def peer_failure(stderr: str, returncode: int, flags: set[str] | None = None) -> str:
    """Why the lbmpy peer gave no figure, in one line: its first error line (or its last line), and
    the fix where it is known (a peer script built for AVX-512 on a CPU without it)."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    err = next((ln for ln in lines if re.search(r"error: ", ln, re.IGNORECASE)), lines[-1] if lines else "")
    why = f"exit status {returncode}" + (f": {err[:240]}" if err else ", no output")
    flags = set((cpuinfo_field("flags") or "").split()) if flags is None else flags
    if "avx512" in stderr.lower() and flags and "avx512f" not in flags:
        why += ("; the peer script targets AVX-512, which this CPU lacks: pass --lbmpy-script with a copy "
                "whose CreateKernelConfig target is ps.Target.available_vector_cpu_targets()[-1]")
    return why


def run_lbmpy(python, script, size, threads, precision, mode) -> tuple[float | None, str | None]:
    """(MLUPS of the lbmpy peer kernel (mode 'aa' or 'pullnt'), None) or (None, why it gave none)."""
    dtype = "float" if precision == "float32" else "double"
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    try:
        done = subprocess.run([python, script, str(size), str(threads), dtype, mode], env=env,
                              capture_output=True, text=True, timeout=900)
    except OSError as e:
        return None, f"cannot start {python} {script}: {e}"
    except subprocess.TimeoutExpired:
        return None, "no result within 900 s"
    m = re.search(r"([0-9.]+) MLUPS", done.stdout)
    if m:
        return float(m.group(1)), None
    return None, peer_failure(done.stderr or done.stdout, done.returncode)


def _record(fl, size, stencil, collision, precision, psm, layout, times, bandwidth, solid=None):
    """One case's record (the JSON line) from its timed runs (seconds a step)."""
    cells = size**3
    itemsize = np.dtype(fl.dtype).itemsize
    bpc = 2 * fl.vs.Q * itemsize
    if psm:
        shape = (size, size, size)
        index, m = solid.index, solid.n_slots
        # the kernel's chunks of 8 cells along z (the last of a row may be short: padded with fluid)
        pad = -shape[2] % 8
        solid_cells = np.pad(index >= 0, ((0, 0), (0, 0), (0, pad)))
        chunk_fraction = float(solid_cells.reshape(shape[0], shape[1], -1, 8).any(axis=3).mean())
        # per slot: B, its cell (int64, read twice: the copy-in and the exchange's copy-out), u_s read
        # and the exchange written (3 each, population dtype). No per-cell solid index: the bulk
        # kernels mark a plane's solid cells from its slots, in cache (generated aa_step)
        bpc += m / cells * (itemsize + 2 * 8 + 2 * 3 * itemsize)
    mlups = cells / statistics.median(times) / 1e6
    return {
        "stencil": stencil, "collision": collision, "precision": precision, "psm": bool(psm),
        "psm_fraction": float(m / cells) if psm else 0.0,
        "psm_chunk_fraction": round(chunk_fraction, 3) if psm else 0.0,
        "psm_layout": layout if psm else None,
        "cells": cells, "threads": numba.get_num_threads(), "mlups": round(mlups, 1),
        "mlups_runs": [round(cells / t / 1e6, 1) for t in times],
        "bytes_per_cell": round(bpc, 1), "state_bytes_per_cell": fl.vs.Q * itemsize,
        "state_bytes": fl.state_bytes, "bandwidth_gbs": round(bandwidth, 1),
        "roofline_fraction": round(mlups * 1e6 * bpc / (bandwidth * 1e9), 3),
    }


def run_group(size, stencil, collision, precision, cases, repeat, steps, bandwidth):
    """Time the ``cases`` ((psm 0/1, layout or None), ...) of one stencil x precision on one lattice,
    interleaved: ``repeat`` rounds, each running every case once (``steps`` steps), the order rotated
    by one case a round. The VM this was developed on moves a case's speed by up to +-30 % within a
    minute, so cases timed one after the other (until session 27) gave PSM / plain ratios from 0.41
    to 1.01 for one kernel; the cases of a round see the same phase. Each PSM case's record gets
    ``psm_over_plain``, the median over the rounds of (plain step time / PSM step time) in the same
    round: the figure the issue 3 floor (>= PSM_FLOOR) is read from. One record per case, in order."""
    shape = (size, size, size)
    fl = Fluid(shape, stencil=stencil, collision=collision, tau=0.6, precision=precision)
    # the form the coupling steps with (psm.PSMField: slots in x-plane order), made once per layout
    solids = [fl.field_of(Solid(*psm_field(shape, layout=layout)))[0] if psm else None
              for psm, layout in cases]
    for solid in solids:
        fl.step(2, solid=solid)  # compile / warm caches
    times = [[] for _ in cases]
    for r in range(repeat):
        for k in range(len(cases)):
            c = (k + r) % len(cases)
            t0 = time.perf_counter()
            fl.step(steps, solid=solids[c])
            times[c].append((time.perf_counter() - t0) / steps)
    recs = [_record(fl, size, stencil, collision, precision, psm, layout, times[c], bandwidth, solids[c])
            for c, (psm, layout) in enumerate(cases)]
    plain = next((c for c, (psm, _) in enumerate(cases) if not psm), None)
    for c, (psm, _) in enumerate(cases):
        if psm and plain is not None:
            paired = [tp / ts for tp, ts in zip(times[plain], times[c], strict=True)]
            recs[c]["psm_over_plain"] = round(statistics.median(paired), 3)
            recs[c]["psm_over_plain_runs"] = [round(v, 3) for v in paired]
            recs[c]["psm_over_plain_floor"] = PSM_FLOOR
    return recs


def run_case(size, stencil, collision, precision, psm, repeat, steps, bandwidth, layout="blobs"):
    """One case alone (its record, no paired ratio): :func:`run_group` of that case."""
    return run_group(size, stencil, collision, precision, [(int(psm), layout if psm else None)], repeat,
                     steps, bandwidth)[0]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m solver.bench lbm", description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--size", type=int, default=200, help="cube edge in cells (default 200)")
    p.add_argument("--repeat", type=int, default=3,
                   help="rounds of timed runs (each case once a round); medians reported")
    p.add_argument("--steps", type=int, default=4, help="steps per timed run (even: both AA parities)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--collision", default="BGK", choices=["BGK", "TRT"])
    p.add_argument("--stencils", default="D3Q19,D3Q15")
    p.add_argument("--precisions", default="float32,float64")
    p.add_argument("--psm", default="0,1", help="comma list of 0/1: plain and/or with PSM on 30%% of cells")
    p.add_argument("--layouts", default="blobs,slab",
                   help="PSM cell layouts (psm_field): blobs (scattered) and/or slab (a bed at the bottom)")
    p.add_argument("--lbmpy", metavar="PYTHON", help="Python with lbmpy 2.0: run the peer side by side")
    p.add_argument("--lbmpy-script", default=PEER_SCRIPT, help="peer benchmark script (default %(default)s)")
    a = p.parse_args(argv)
    if a.size < 2 or a.repeat < 1 or a.steps < 1:
        p.error("--size >= 2, --repeat >= 1 and --steps >= 1 are required")
    check_lists(p, ("--stencils", a.stencils, STENCILS), ("--precisions", a.precisions, PRECISIONS),
                ("--layouts", a.layouts, LAYOUTS), ("--psm", a.psm, ("0", "1")))
    if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
        p.error(f"--threads {a.threads}: must lie in [1, {numba.config.NUMBA_NUM_THREADS}] (Numba's threads "
                "here, NUMBA_NUM_THREADS)")
    numba.set_num_threads(a.threads)
    if not a.json:
        print(machine_line(), flush=True)
    bw_cache = {}
    for precision in a.precisions.split(","):
        for stencil in a.stencils.split(","):
            q = 19 if stencil == "D3Q19" else 15
            footprint = q * np.dtype(precision).itemsize * a.size**3
            if footprint not in bw_cache:  # roof on the same footprint (the L3 cache here is large)
                mib = max(16, footprint // 2 // 2**20)
                bw_cache[footprint] = stream.measure_all(a.threads, mib=mib, repeat=3)["update_gbs"]
            cases = [(int(s), lay) for s in a.psm.split(",") for lay in
                     ((None,) if int(s) == 0 else tuple(a.layouts.split(",")))]
            peer, peer_err = {}, {}
            if a.lbmpy and stencil == "D3Q19" and any(not psm for psm, _ in cases):
                for mode in ("aa", "pullnt"):
                    peer[mode], why = run_lbmpy(a.lbmpy, a.lbmpy_script, a.size, a.threads, precision, mode)
                    if why:
                        peer_err[mode] = why
                        print(f"lbmpy peer ({mode}, {precision}) gave no figure: {why}", file=sys.stderr,
                              flush=True)
            recs = run_group(a.size, stencil, a.collision, precision, cases, a.repeat, a.steps,
                             bw_cache[footprint])
            for r in recs:
                for mode, key in (("aa", "lbmpy_aa_mlups"), ("pullnt", "lbmpy_pull_mlups")):
                    if mode in peer and not r["psm"]:
                        r[key] = peer[mode]
                        ratio = round(r["mlups"] / peer[mode], 3) if peer[mode] else None
                        r[key.replace("_mlups", "_ratio")] = ratio
                        if mode in peer_err:
                            r[key.replace("_mlups", "_error")] = peer_err[mode]
                if a.json:
                    print(json.dumps(r | {"machine": machine()}), flush=True)
                    continue
                lay = f" ({r['psm_layout']})" if r["psm"] else ""
                pair = ""
                if "psm_over_plain" in r:
                    met = "met" if r["psm_over_plain"] >= PSM_FLOOR else "NOT met"
                    pair = f"; PSM/plain {r['psm_over_plain']:.3f} paired (floor {PSM_FLOOR}: {met})"
                print(f"{r['stencil']} {r['collision']} {r['precision']:7s} psm={int(r['psm'])}{lay}: "
                      f"{r['mlups']:7.1f} MLUPS (runs {r['mlups_runs']}), {r['bytes_per_cell']} B/cell, "
                      f"roof {r['bandwidth_gbs']} GB/s -> {100 * r['roofline_fraction']:.0f}%{pair}",
                      flush=True)
                if "lbmpy_aa_mlups" in r:
                    part = [f"{name} {r[k + '_mlups']} MLUPS (ours/{name} {r[k + '_ratio']})"
                            if r[k + "_mlups"] else f"{name}: no figure (stderr says why)"
                            for name, k in (("AA", "lbmpy_aa"), ("pull", "lbmpy_pull"))]
                    print(f"    lbmpy same size/precision/threads: {part[0]}, {part[1]}", flush=True)
    return 0
