"""The in-place Numba AA kernel reproduces the readable NumPy reference step to round-off,
for every stencil x collision x precision x face kind (and PSM weighting), after odd and even
numbers of steps (both AA parities)."""

import numpy as np
import pytest

from solver.lbm import Fluid
from solver.lbm.equilibrium import equilibrium
from solver.lbm.faces import parse_faces
from solver.lbm.psm import weight
from solver.lbm.reference import reference_step

SHAPE = (6, 5, 7)
W0 = ("wall", (0.0, 0.0, 0.0))
FACE_SETS = {
    "periodic": {},
    "moving_walls_y": {"y-": ("wall", (0.02, 0.0, -0.01)), "y+": ("wall", (-0.03, 0.0, 0.01))},
    "pressure_x_walls_y": {"x-": ("pressure", 1.01), "x+": ("pressure", 0.99), "y-": W0, "y+": W0},
    "closed_box": {"x-": W0, "x+": ("wall", (0.0, 0.02, 0.01)), "y-": W0, "y+": W0, "z-": W0,
                   "z+": ("wall", (0.03, -0.01, 0.0))},
    "pressure_z_walls_xy": {"z-": ("pressure", 1.02), "z+": ("pressure", 0.98), "x-": W0,
                            "x+": ("wall", (0.0, 0.01, 0.02)), "y-": ("pressure", 1.0),
                            "y+": ("pressure", 1.0)},
    # the seepage column's faces: resting walls around, pressure below and above (the wall rows run
    # the bulk kernels, on the odd step by slot swaps, and their z ends the lines of each y class)
    "column": {"z-": ("pressure", 1.02), "z+": ("pressure", 0.98), "x-": W0, "x+": W0, "y-": W0, "y+": W0},
    # resting walls on both faces of an axis: on the odd step the periodic bulk kernels around a swap
    # of slot pairs (solver/lbm/wall_swaps.py) -- a channel between z walls (links that also wrap
    # through periodic x or y faces), and a box of six resting walls (edges and corners)
    "walls_z": {"z-": W0, "z+": W0},
    "resting_box": {f: W0 for f in ("x-", "x+", "y-", "y+", "z-", "z+")},
}
# round-off budget: a few ulps of f ~ 0.3 accumulated over three steps
ATOL = {"float32": 3e-6, "float64": 1e-14}


def _initial(vs, rng):
    rho = 1.0 + 0.02 * rng.standard_normal(SHAPE)
    u = 0.03 * rng.standard_normal((3,) + SHAPE)
    f = equilibrium(rho, u, vs)
    return f * (1.0 + 0.05 * rng.standard_normal(f.shape))  # add non-equilibrium parts


def _solid(rng, tau, weighting):
    index = np.full(SHAPE, -1, dtype=np.int32)
    mask = rng.random(SHAPE) < 0.3
    m = int(mask.sum())
    index[mask] = rng.permutation(m).astype(np.int32)
    phi = rng.random(m)
    phi[:3] = 1.0
    u_s = 0.02 * rng.standard_normal((m, 3))
    return index, phi, u_s


@pytest.mark.parametrize("faces", list(FACE_SETS))
@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("collision", ["BGK", "TRT"])
@pytest.mark.parametrize("stencil", ["D3Q15", "D3Q19"])
def test_kernel_matches_reference(stencil, collision, precision, faces):
    rng = np.random.default_rng(1)
    F = (1e-4, -2e-4, 3e-4)
    fl = Fluid(SHAPE, stencil=stencil, collision=collision, tau=0.7, magic=0.2, precision=precision,
               faces=FACE_SETS[faces], body_force=F)
    f = _initial(fl.vs, rng)
    fl.load_populations(f)
    f_ref = fl.populations().astype(np.float64)  # the same rounded start
    kind, value = parse_faces(FACE_SETS[faces])
    for n in range(1, 4):
        fl.step()
        f_ref, _ = reference_step(f_ref, fl.vs, collision, 0.7, kind, value, magic=0.2, body_force=F)
        np.testing.assert_allclose(fl.populations(), f_ref, rtol=0, atol=ATOL[precision], err_msg=f"step {n}")
    rho_ref = f_ref.sum(axis=0)
    np.testing.assert_allclose(fl.density(), rho_ref, rtol=0, atol=20 * ATOL[precision])


@pytest.mark.parametrize("face_set", ["pressure_z_walls_xy", "moving_walls_y", "column", "walls_z",
                                      "resting_box"])
@pytest.mark.parametrize("weighting", ["paper", "noble_torczynski"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("collision", ["BGK", "TRT"])
@pytest.mark.parametrize("stencil", ["D3Q15", "D3Q19"])
def test_psm_kernel_matches_reference(stencil, collision, precision, weighting, face_set):
    """Solid on 30% of the cells, with z faces (the z-end lines of the general path) and with periodic
    z (the odd step's wrap cells in the bulk kernels)."""
    rng = np.random.default_rng(2)
    faces = FACE_SETS[face_set]
    F = (0.0, 1e-4, -1e-4)
    tau = 0.9
    fl = Fluid(SHAPE, stencil=stencil, collision=collision, tau=tau, precision=precision, faces=faces,
               body_force=F, weighting=weighting)
    fl.load_populations(_initial(fl.vs, rng))
    f_ref = fl.populations().astype(np.float64)
    kind, value = parse_faces(faces)
    index, phi, u_s = _solid(rng, tau, weighting)
    B = weight(phi, tau, weighting).astype(fl.dtype).astype(np.float64)
    u_s_r = u_s.astype(fl.dtype).astype(np.float64)
    exchange = np.zeros((phi.size, 3))
    for n in range(1, 3):
        fl.step(solid=(index, phi, u_s, exchange))
        f_ref, ex_ref = reference_step(f_ref, fl.vs, collision, tau, kind, value, body_force=F,
                                       solid=(index, B, u_s_r, weighting == "noble_torczynski"))
        np.testing.assert_allclose(fl.populations(), f_ref, rtol=0, atol=ATOL[precision], err_msg=f"step {n}")
        np.testing.assert_allclose(exchange, ex_ref, rtol=0, atol=10 * ATOL[precision])


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("stencil", ["D3Q15", "D3Q19"])
def test_psm_row_segments_match_reference(stencil, precision):
    """Rows cut into chunks of CHUNK = 8 cells (codegen._driver): chunks with solid on the PSM body
    (B = 0 on their fluid cells), a fluid chunk between them ([16, 24) even, [17, 25) odd) and
    fluid-only rows on the plain one, a short last chunk (the odd step's [33, 39)), and solid on the
    periodic z ends (the odd step's wrap cells: one-cell segments with wrapped z offsets,
    codegen._z_indices); the same to round-off as the reference."""
    rng = np.random.default_rng(3)
    shape = (4, 5, 40)
    tau = 0.8
    fl = Fluid(shape, stencil=stencil, collision="TRT", tau=tau, precision=precision,
               body_force=(1e-4, 0.0, 2e-4), weighting="noble_torczynski")
    fl.load_populations(_initial_shape(fl.vs, rng, shape))
    f_ref = fl.populations().astype(np.float64)
    mask = np.zeros(shape, dtype=bool)
    for z0, z1 in ((0, 2), (4, 8), (12, 14), (30, 33), (39, 40)):  # gaps of 2, 4, 16 and 6 cells
        mask[:, 1:4, z0:z1] = True
    mask[:, 2, 14:30] = True  # one row solid over the long gap
    mask[:, 4] = False        # fluid-only rows
    index = np.full(shape, -1, dtype=np.int32)
    m = int(mask.sum())
    index[mask] = rng.permutation(m).astype(np.int32)
    phi = rng.random(m)
    u_s = 0.02 * rng.standard_normal((m, 3))
    B = weight(phi, tau, "noble_torczynski").astype(fl.dtype).astype(np.float64)
    u_s_r = u_s.astype(fl.dtype).astype(np.float64)
    kind, value = parse_faces({})
    exchange = np.zeros((m, 3))
    for n in range(1, 3):
        fl.step(solid=(index, phi, u_s, exchange))
        f_ref, ex_ref = reference_step(f_ref, fl.vs, "TRT", tau, kind, value, body_force=(1e-4, 0.0, 2e-4),
                                       solid=(index, B, u_s_r, True))
        np.testing.assert_allclose(fl.populations(), f_ref, rtol=0, atol=ATOL[precision], err_msg=f"step {n}")
        np.testing.assert_allclose(exchange, ex_ref, rtol=0, atol=10 * ATOL[precision])


def _initial_shape(vs, rng, shape):
    rho = 1.0 + 0.02 * rng.standard_normal(shape)
    u = 0.03 * rng.standard_normal((3,) + shape)
    f = equilibrium(rho, u, vs)
    return f * (1.0 + 0.05 * rng.standard_normal(f.shape))


@pytest.mark.parametrize("n", [1, 3])
def test_trusted_solid_list_writes_every_slot(n):
    """``check=False`` (a solid list valid by construction: every slot has one cell) skips the zeroing:
    the kernel writes each slot's exchange on the first step and adds on the later ones, so a buffer
    full of NaN comes out equal to the checked path's, general path (walls, pressure) included."""
    faces = FACE_SETS["pressure_z_walls_xy"]
    out = []
    for check in (True, False):
        fl = Fluid(SHAPE, stencil="D3Q19", collision="TRT", tau=0.9, precision="float64", faces=faces,
                   body_force=(0.0, 1e-4, -1e-4), weighting="noble_torczynski")
        fl.load_populations(_initial(fl.vs, np.random.default_rng(5)))
        index, phi, u_s = _solid(np.random.default_rng(6), 0.9, "noble_torczynski")
        exchange = np.full((phi.size, 3), np.nan) if not check else np.zeros((phi.size, 3))
        fl.step(n, solid=(index, phi, u_s, exchange), check=check)
        out.append((fl.populations(), exchange))
    assert np.isfinite(out[1][1]).all()
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
