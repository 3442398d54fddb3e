"""The slot pairs of resting walls on the odd AA step (solver/lbm/wall_swaps.py).

The periodic bulk kernels reproduce the general path's bounce-back only if every crossing link's
slot is in exactly one pair with the slot the bounce-back reads, and only where no cell of the
general path can touch a swapped slot. The step itself is checked against the NumPy reference in
test_kernel_matches_reference.py (face sets "column", "walls_z", "resting_box")."""

import numpy as np
import pytest

from solver.lbm import Fluid, wall_swaps

W0 = ("wall", (0.0, 0.0, 0.0))
P = ("pressure", 1.0)


@pytest.mark.parametrize(("faces", "swapped"), [
    ({}, "------"),
    ({"z-": W0, "z+": W0}, "----zz"),
    ({"x-": W0, "x+": W0, "y-": W0, "y+": W0, "z-": P, "z+": P}, "xxyy--"),
    ({f: W0 for f in ("x-", "x+", "y-", "y+", "z-", "z+")}, "xxyyzz"),
    # a moving wall, or a pressure face on x or y: their rows keep the general path, so no swaps
    ({"x-": W0, "x+": ("wall", (0.0, 0.01, 0.0)), "z-": W0, "z+": W0}, "------"),
    ({"x-": P, "x+": P, "y-": W0, "y+": W0}, "------"),
    # one resting wall whose opposite face is a pressure face: that axis is not swapped
    ({"z-": W0, "z+": P}, "------"),
])
def test_swapped_faces(faces, swapped):
    fl = Fluid((5, 4, 6), faces=faces)
    assert "".join("xxyyzz"[k] if s else "-" for k, s in enumerate(fl._swap_faces)) == swapped
    assert (fl._swaps.shape[0] > 0) == ("x" in swapped or "y" in swapped or "z" in swapped)


def test_no_swaps_without_a_z_bulk():
    """nz <= 2: every row takes the general path, which reads unswapped slots."""
    fl = Fluid((5, 4, 2), faces={f: W0 for f in ("x-", "x+", "y-", "y+", "z-", "z+")})
    assert fl._swaps.shape[0] == 0


@pytest.mark.parametrize("stencil", ["D3Q15", "D3Q19"])
def test_pairs_are_disjoint_and_cover_every_crossing_link(stencil):
    """A box of resting walls: each slot in at most one pair; every link that leaves the box at a cell
    pairs its periodic slot (a, wrap(X + c_a)) with its bounce-back slot (abar, X)."""
    shape = (5, 4, 6)
    fl = Fluid(shape, stencil=stencil, faces={f: W0 for f in ("x-", "x+", "y-", "y+", "z-", "z+")})
    pairs = wall_swaps.swap_pairs(shape, fl._ci, fl._opp, fl._swap_faces, fl.face_kind)
    # the runs the step swaps expand to exactly these pairs
    runs = fl._swaps
    k = np.arange(runs[:, 8].max())[None, :]
    keep = (k < runs[:, 8:9]).ravel()
    exp = np.repeat(runs[:, :8], runs[:, 8].max(), axis=0)
    exp[:, 3] += np.tile(k, (len(runs), 1)).ravel()
    exp[:, 7] += np.tile(k, (len(runs), 1)).ravel()
    np.testing.assert_array_equal(exp[keep], pairs)
    slots = np.concatenate([pairs[:, :4], pairs[:, 4:]])
    assert len(np.unique(slots, axis=0)) == len(slots)
    got = {tuple(p[:4]): tuple(p[4:]) for p in pairs} | {tuple(p[4:]): tuple(p[:4]) for p in pairs}
    c, opp = fl.vs.c, fl.vs.opp
    n = 0
    for X in np.ndindex(*shape):
        for a in range(1, fl.vs.Q):
            T = np.array(X) + c[a]
            if np.all((T >= 0) & (T < shape)):
                continue
            n += 1
            assert got[(a, *np.mod(T, shape))] == (opp[a], *X)
    assert n == 2 * len(pairs)
