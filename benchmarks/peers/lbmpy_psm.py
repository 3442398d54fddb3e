"""The lbmpy 2.0 peer of the PSM floor: its D3Q19 SRT in-place (AA) kernel, plain and with its
partially saturated cells collision (``PSMConfig``: a fraction field B and an object velocity field
per cell, branch-free, so every cell pays the PSM arithmetic; ``create_psm_update_rule``, the
branching form, is not available in lbmpy 2.0), on the same lattice size, precision and threads as
``python -m solver.bench lbm``; B = 0.5 on 30 % of the cells at random, 0 elsewhere.

Run with a Python that has lbmpy 2.0 (not a dependency of this package), alternating the two modes
so that each pair sees the same phase of a noisy machine::

    for m in aa psm aa psm; do PYTHON benchmarks/peers/lbmpy_psm.py 200 2 float $m; done

Usage: ``lbmpy_psm.py N threads float|double aa|psm``. Prints MLUPS (the median step time of >= 3 s).
"""

import sys
import time

import numpy as np
import pystencils as ps
from lbmpy import LBMConfig, LBMOptimisation, LBStencil, Method, Stencil
from lbmpy.advanced_streaming.utility import Timestep
from lbmpy.creationfunctions import create_lb_update_rule
from lbmpy.partially_saturated_cells import PSMConfig

N, THREADS, DTYPE, MODE = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
ST = LBStencil(Stencil.D3Q19)
NPDT = np.float64 if DTYPE == "double" else np.float32
src = ps.fields(f"src({ST.Q}): {DTYPE}[3D]", layout="fzyx")
frac = ps.fields(f"B(1): {DTYPE}[3D]", layout="fzyx")
vel = ps.fields(f"us(3): {DTYPE}[3D]", layout="fzyx")


def config():
    c = ps.CreateKernelConfig(target=ps.Target.available_vector_cpu_targets()[-1], default_dtype=DTYPE)
    c.cpu.openmp.enable = THREADS > 1
    if THREADS > 1:
        c.cpu.openmp.num_threads = THREADS
    c.cpu.vectorize.enable = True
    c.cpu.vectorize.assume_inner_stride_one = True
    return c


def field(q, value):
    a = np.full((q, N + 2, N + 2, N + 2), value, dtype=NPDT)
    return a.transpose(3, 2, 1, 0)


kernels = []
for t in (Timestep.EVEN, Timestep.ODD):
    kw = dict(stencil=ST, method=Method.SRT, relaxation_rate=1.8, compressible=False, streaming_pattern="aa",
              timestep=t)
    if MODE == "psm":
        kw["psm_config"] = PSMConfig(fraction_field=frac, object_velocity_field=vel)
    opt = LBMOptimisation(symbolic_field=src, cse_global=True)
    rule = create_lb_update_rule(lbm_config=LBMConfig(**kw), lbm_optimisation=opt)
    kernels.append(ps.create_kernel(rule, config=config()).compile())
f = field(ST.Q, 1.0 / ST.Q)
args = {"src": f}
if MODE == "psm":
    b = field(1, 0.0)
    b[..., 0][np.random.default_rng(0).random(b.shape[:3]) < 0.3] = 0.5
    args.update(B=b, us=field(3, 0.0))
times = []
for i in range(2):
    kernels[i % 2](**args)
t_end = time.perf_counter() + 3.0
i = 0
while time.perf_counter() < t_end or len(times) < 6:
    t0 = time.perf_counter()
    kernels[i % 2](**args)
    times.append(time.perf_counter() - t0)
    i += 1
mlups = N**3 / float(np.median(times)) * 1e-6
print(f"lbmpy D3Q19 SRT {MODE} {DTYPE} N={N} threads={THREADS}: {mlups:.1f} MLUPS")
