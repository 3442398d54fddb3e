"""The generated bulk kernels (solver/lbm/codegen.py): committed files are current, the straight-line
loop bodies read no value carried over from the previous cell, the z loops vectorise, and float32
kernels contain no float64 arithmetic (no ``fpext`` in the LLVM IR)."""

import ast
import re

import numpy as np
import pytest
from numba import njit

from solver.lbm import D3Q15, D3Q19, codegen
from solver.lbm._numba_noalias import NOALIAS, ROW_OPTIONS


@pytest.mark.parametrize("vs", [D3Q15, D3Q19], ids=lambda v: v.name)
def test_committed_modules_equal_a_fresh_generation(vs):
    """Regenerate with ``python -m solver.lbm.codegen`` if this fails."""
    assert codegen.module_path(vs).read_text() == codegen.generate(vs)


@pytest.mark.parametrize("vs", [D3Q15, D3Q19], ids=lambda v: v.name)
def test_loop_bodies_have_no_carried_values(vs):
    """Every local read in a cell loop body is assigned earlier in the same iteration (or before the
    loop): a name clash between a constant and a per-cell value would silently mix cells."""
    tree = ast.parse(codegen.generate(vs))
    checked = 0
    kernels = ("row_", "plane_")
    for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith(kernels)):
        loop = next(n for n in ast.walk(fn) if isinstance(n, ast.For) and n.target.id == "z")
        assigned = {t.id for s in loop.body for t in getattr(s, "targets", []) if isinstance(t, ast.Name)}
        seen = set()
        for s in loop.body:
            loads = {n.id for n in ast.walk(s.value) if isinstance(n, ast.Name)}
            assert not (loads & assigned) - seen, (fn.name, ast.unparse(s))
            seen |= {t.id for t in s.targets if isinstance(t, ast.Name)}
        checked += 1
    assert checked == 2  # row_aa, plane_mix (each both AA parities)


@pytest.mark.parametrize("vs", [D3Q15, D3Q19], ids=lambda v: v.name)
def test_plane_kernel_assigns_each_name_once(vs):
    """codegen._single_assignment: in the plane kernel (two bodies, PSM and plain, and the PSM blend's
    updates) every local name is assigned by one statement only, so Numba's SSA reconstruction has no
    name to rebuild (it cost ~1 s of cold compile per stencil x precision before)."""
    tree = ast.parse(codegen.generate(vs))
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "plane_mix")
    counts: dict[str, int] = {}
    for node in ast.walk(fn):
        if isinstance(node, ast.Assign | ast.For):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                        counts[n.id] = counts.get(n.id, 0) + 1
    assert counts and {k: v for k, v in counts.items() if v > 1} == {}


def _python_callable(options: dict) -> dict:
    """The kernels' Numba options for a fresh copy called from the test: uncached, with a CPython
    wrapper (the package's copies are called from Numba only)."""
    return {k: v for k, v in options.items() if k not in ("cache", "no_cpython_wrapper")}


def _compiled(vs, name, dtype):
    """A fresh (uncached, so inspectable) compilation of one generated row kernel."""
    src = codegen.generate(vs)
    tree = ast.parse(src)
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
    fn.decorator_list = []
    ns = {"np": np}
    exec(compile(ast.Module(body=[fn], type_ignores=[]), "<generated>", "exec"), ns)
    opts = _python_callable(ROW_OPTIONS)
    kern = njit(**opts)(ns[name])
    g = [np.ones((3, 3, 16), dtype) / vs.Q for _ in range(vs.Q)]
    prm = codegen.make_prm(vs, 1.6, 1.6, (0, 0, 0), dtype)
    kern(*g, 1, 0, 3, 1, 15, -1, 1, 1, prm)  # x, y0, y1, z0, z1, zmo, zpo, s, prm
    return kern.inspect_llvm(kern.signatures[0])


@pytest.mark.skipif(not NOALIAS, reason="this Numba has no noalias flag: kernels run unvectorised")
@pytest.mark.parametrize("name,dtype", [("row_aa", np.float32), ("row_aa", np.float64)])
def test_bulk_loop_vectorises_without_promotion(name, dtype):
    ir = _compiled(D3Q19, name, dtype)
    scalar = "float" if dtype == np.float32 else "double"
    assert re.search(rf"<\d+ x {scalar}>", ir), "the z loop did not vectorise"
    if dtype == np.float32:
        assert "fpext" not in ir and "double" not in ir, "float32 kernel promotes to float64"


@pytest.mark.skipif(not NOALIAS, reason="this Numba has no noalias flag: kernels run unvectorised")
def test_psm_loop_vectorises():
    """The plane kernel by segments (codegen._plane_mix): its three z loops (PSM, plain forced, plain
    unforced) vectorise, in float32."""
    src = codegen.generate(D3Q15)
    tree = ast.parse(src)
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "plane_mix")
    fn.decorator_list = []
    ns = {"np": np}
    exec(compile(ast.Module(body=[fn], type_ignores=[]), "<generated>", "exec"), ns)
    kern = njit(**_python_callable(ROW_OPTIONS))(ns["plane_mix"])
    g = [np.ones((3, 3, 16), np.float32) / 15 for _ in range(15)]
    row = [np.zeros(3 * 16, np.float32) for _ in range(4)]  # B, u_s (the exchange written over u_s)
    seg_ptr = np.array([0, 0, 2, 2])
    seg_lo, seg_hi = np.array([1, 8]), np.array([8, 15])
    seg_psm = np.array([True, False])
    seg_zmo, seg_zpo = np.array([-1, -1]), np.array([1, 1])
    prm = codegen.make_prm(D3Q15, 1.6, 1.6, (0, 0, 0), np.float32)
    kern(*g, 1, 0, 3, seg_ptr, seg_lo, seg_hi, seg_psm, seg_zmo, seg_zpo, 1, True, prm, *row, np.float32(1))
    ir = kern.inspect_llvm(kern.signatures[0])
    assert re.search(r"<\d+ x float>", ir) and "fpext" not in ir
    assert len(re.findall(r"^vector\.body\d*:", ir, re.M)) >= 3, "one of the three z loops did not vectorise"


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_one_compiled_driver_with_and_without_solid(precision):
    """A lattice stepped without and with solid runs one compiled ``aa_step``: the placeholder slot
    arrays of a step without solid have a PSM field's types exactly (u_s and the exchange in the
    population dtype). A second signature is a second cold compile of the largest kernel (~4.5 s per
    stencil, measured in session 17)."""
    from solver.lbm import Fluid

    shape = (6, 5, 8)
    idx = np.full(shape, -1, np.int32)
    idx[2:4, 1:3, 2:6] = np.arange(16, dtype=np.int32).reshape(2, 2, 4)
    fl = Fluid(shape, stencil="D3Q15", collision="TRT", tau=0.7, precision=precision)
    fl.step(2)
    fl.step(2, solid=(idx, np.full(16, 0.5), np.zeros((16, 3))))
    mine = [s for s in fl._gen.aa_step.signatures if str(s[2].dtype) == precision]
    assert len(mine) == 1, f"aa_step compiled {len(mine)} times for {precision}: {mine}"


@pytest.mark.skipif(not NOALIAS, reason="this Numba has no noalias flag: kernels run unvectorised")
@pytest.mark.parametrize("name", ["body_velocity_plane", "body_loads_plane"])
def test_rigid_body_lane_loops_vectorise(name):
    """kernels.body_velocity_plane / body_loads_plane (the coupled step's u_s and load passes over the
    runs of psm.body_runs): the loop over a run's LANES lanes vectorises (float64 vectors). With the
    lane count a compile-time constant LLVM unrolled it fully first and left it scalar (measured 2.5-4x
    slower), so the kernels read it from the shares' shape; this keeps that from regressing."""
    from solver.lbm import kernels
    from solver.lbm._numba_noalias import EXACT_OPTIONS

    kern = njit(**_python_callable(EXACT_OPTIONS))(getattr(kernels, name).py_func)
    buf = [np.zeros(64, np.float32) for _ in range(3)]
    ent_p, ent_ii = np.zeros(1, np.int64), np.zeros(1, np.int64)
    ent_r = np.array([[0, 2]], np.int64)
    meta = np.array([[0, 3, 5], [8, 4, 5]], np.int32)
    rw = np.ones((2, kernels.LANES))
    x3 = np.zeros((1, 3))
    if name == "body_velocity_plane":
        kern(*buf, 0, 1, ent_p, ent_ii, ent_r, meta, rw, x3, x3 + 0.01, x3 + 0.001)
    else:
        kern(*buf, 0, 1, ent_p, ent_ii, ent_r, meta, rw, x3, np.zeros((1, 6)), np.zeros((6, kernels.LANES)))
    ir = kern.inspect_llvm(kern.signatures[0])
    assert re.search(r"<\d+ x double>", ir), "the lane loop did not vectorise"


def test_face_rules_call_reflect_links_without_a_literal():
    """A literal argument (``f(..., 1, ...)`` or a counter started at ``0``) makes Numba compile the
    callee once more for ``Literal[int](1)`` / ``Literal[int](0)``: _reflect_links had three
    signatures, ~1.7 s of the cold compile (session 21, measured). Its callers ``_reflect`` (a row) and
    ``_reflect_line`` (a z-end line) are typed afresh here (copies without the cache, whatever the
    cache holds: a cached driver brings its callees' code, not their signatures) on a lattice with
    resting and moving walls and pressure faces; every signature they give _reflect_links is free of
    literals."""
    from solver.lbm import Fluid, kernels

    W = ("wall", (0.0, 0.0, 0.0))
    faces = {"x-": W, "x+": ("wall", (0.0, 0.01, 0.0)), "z-": ("pressure", 1.01), "z+": ("pressure", 0.99)}
    nx, ny, nz = 6, 5, 8
    fl = Fluid((nx, ny, nz), stencil="D3Q15", collision="TRT", tau=0.7, precision="float64", faces=faces)
    reflect = njit(kernels._reflect.py_func)
    reflect_line = njit(kernels._reflect_line.py_func)
    rng = np.random.default_rng(0)
    Q = fl.vs.Q
    buf, out = rng.uniform(0.01, 0.1, (Q, nz)), rng.uniform(0.01, 0.1, (Q, nz))
    mom = [np.full(nz, 1.0)] + [rng.uniform(-0.01, 0.01, nz) for _ in range(4)]
    consts = (fl._ci, fl._c, fl._w, fl._opp, fl.face_kind, fl.face_value, fl._prm)
    reflect(buf, out, 0, 0, (nx, ny, nz), *consts, *mom)
    ys = np.arange(1, ny - 1, dtype=np.int64)
    bl, ol = rng.uniform(0.01, 0.1, (Q, len(ys))), rng.uniform(0.01, 0.1, (Q, len(ys)))
    reflect_line(bl, ol, 2, ys, 0, (nx, ny, nz), *consts, *[m[: len(ys)].copy() for m in mom])
    sigs = kernels._reflect_links.signatures
    assert sigs, "the faces did not reach _reflect_links"
    assert not [s for s in sigs if "Literal" in str(s)], sigs
