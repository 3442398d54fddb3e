"""Numba options of the generated row kernels, with ``noalias`` on the array arguments.

Numba has a ``noalias`` compiler flag (``numba.core.compiler.Flags.noalias``: every pointer argument
gets LLVM's ``noalias`` attribute) but does not map it to a decorator option; we add that mapping.
It is truthful for the row kernels: their Q population arguments are the disjoint slices ``f[a]`` of
one state array, and the PSM row buffers are separate arrays. Without it LLVM would need ~Q^2 runtime
alias checks and does not vectorise. If a future Numba drops the flag the kernels still run (and are
still correct), only slower: ``NOALIAS`` then reads False.
"""

from __future__ import annotations

try:
    from numba.core import compiler, cpu, options

    if "noalias" not in compiler.Flags.options:
        raise ImportError("numba Flags has no noalias")
    if not hasattr(cpu.CPUTargetOptions, "noalias"):
        cpu.CPUTargetOptions.noalias = options._mapping("noalias")
    NOALIAS = True
except (ImportError, AttributeError):  # pragma: no cover - depends on the Numba version
    NOALIAS = False

# contract: fused multiply-add; reassoc/nsz: free reordering of the straight-line sums. No nnan/ninf
# (a NaN must stay visible). error_model "numpy": a division never raises, so 1/rho vectorises.
FASTMATH = {"contract", "reassoc", "nsz", "arcp"}
# Kernels called only from other Numba functions, never from Python: no CPython wrapper. Numba builds
# one per compiled function (it unboxes every argument from a Python object), and for kernels of 20-45
# array arguments it is a large part of each LLVM module to optimise and code-generate. Cold compile of
# every LBM kernel, both stencils and precisions: 70.8 -> 62.6 s (-12 %; medians of 3 alternating
# fresh-cache runs, session 15, the VM in a slow phase). The entry points (aa_step, aa_moments,
# aa_check, aa_populations) keep theirs. No kernel is passed as a first-class function, so none needs
# the C-callable wrapper either (``no_cfunc_wrapper``; aa_step's was 4 % of its LLVM module; the
# compile-time gain was within the VM's noise).
CALLEE_OPTIONS = dict(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
# the entry points, called from Python threads (fluid.run_slabs) without the GIL
ENTRY_OPTIONS = dict(cache=True, nogil=True, no_cfunc_wrapper=True)
ROW_OPTIONS = dict(CALLEE_OPTIONS, fastmath=FASTMATH, error_model="numpy", nogil=True)
# the rigid-body passes (kernels.body_velocity_plane, body_loads_plane): no fastmath (u_s the same bits
# as the coupling's standalone kernel), noalias so that a run's fixed-width lanes vectorise
EXACT_OPTIONS = dict(CALLEE_OPTIONS, error_model="numpy", nogil=True)
if NOALIAS:
    ROW_OPTIONS["noalias"] = True
    EXACT_OPTIONS["noalias"] = True
