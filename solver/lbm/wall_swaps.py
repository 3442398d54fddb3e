"""Resting walls on the odd AA step by the periodic bulk kernels and a swap of slot pairs.

Half-way bounce-back at a resting wall, in the AA pattern (kernels.py): on the odd step the reader of
a population whose link crosses the wall reads slot ``abar`` of its own cell instead of the
neighbour's, and writes the reflected population (unchanged, the wall rests) to the same slot. The
generated bulk kernels (codegen.py, mirrored form: population a's slot on the odd step is array a at
``X + c_a``) know only periodic neighbours: at a wall cell X they access array a at ``wrap(X + c_a)``.

That wrapped slot belongs in the walled box to no cell (its cell ``wrap(X + c_a) - c_a`` lies
outside), and the own slot (array ``abar`` at X) is the one the periodic kernel gives to the cell
``X' = wrap(X + c_a)`` on the opposite wall, for its population abar -- whose link crosses that wall,
and whose own slot is array a at X'. So the two cells' crossing links form a pair of slots,

    (array a, wrap(X + c_a))  <->  (array abar, X),

each read by the periodic kernel where the other cell's bounce-back reads. Swapping every such pair
before the odd step, running the periodic kernels, and swapping back after it is exactly the
bounce-back of both (each slot is read and written by one cell per AA step). A diagonal link at an
edge of two such walls pairs the same way (its target is wrapped on both axes).

Where it applies (:func:`swap_faces`): an axis both of whose faces are resting walls. No cell that
still takes the general path on the odd step may touch a swapped slot: every x and y face must be
periodic or such a wall (rows on other x/y faces would read their own slots of a swapped pair), and
the z axis needs a bulk (nz > 2). z faces of another kind keep their z-end lines (kernels.py): a link
that crosses a swapped wall and such a z face is not swapped, the line reads its own slot as before.
Before (session 17), the rows on the walls' faces took the general path on the odd step (~68 ns a
cell; 30 x 30 x 71 column with walls in x and y, 1 thread: 0.30 ms of a 0.98 ms step).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solver.lbm._numba_noalias import ENTRY_OPTIONS
from solver.lbm.faces import PERIODIC, WALL


def swap_faces(face_kind: np.ndarray, face_value: np.ndarray, shape) -> np.ndarray:
    """bool (6,): the faces whose resting-wall links the odd step handles by slot swaps (module
    docstring); all False where the rule does not apply."""
    resting = np.array([face_kind[f] == WALL and not np.any(face_value[f, :3]) for f in range(6)])
    axes = [bool(resting[2 * a] and resting[2 * a + 1]) for a in range(3)]
    out = np.zeros(6, bool)
    if shape[2] <= 2:
        return out
    for a in (0, 1):
        if not axes[a] and not (face_kind[2 * a] == PERIODIC and face_kind[2 * a + 1] == PERIODIC):
            return out
    for a in range(3):
        out[2 * a] = out[2 * a + 1] = axes[a]
    return out


def swap_pairs(shape, c: np.ndarray, opp: np.ndarray, swapped: np.ndarray,
               face_kind: np.ndarray) -> np.ndarray:
    """int64 (P, 8): the slot pairs (a, x, y, z) <-> (abar, x', y', z') of the swapped faces' crossing
    links (module docstring), each pair once (a < abar), ordered by a and cell. A link crosses the
    faces of the axes along which its target leaves the box and which are not periodic (there it
    wraps); it is swapped when all the faces it crosses are swapped ones."""
    shape = np.asarray(shape, np.int64)
    axes = np.array([swapped[0], swapped[2], swapped[4]])
    periodic = np.array([face_kind[2 * a] == PERIODIC for a in range(3)])
    # the cells a crossing link can start from: the layers on the swapped faces
    shell = np.zeros(tuple(shape), bool)
    for ax in range(3):
        if axes[ax]:
            lo = [slice(None)] * 3
            lo[ax] = [0, shape[ax] - 1]
            shell[tuple(lo)] = True
    X = np.argwhere(shell).astype(np.int64)
    rows = []
    for a in range(1, c.shape[0]):
        b = int(opp[a])
        if not a < b:
            continue
        T = X + c[a]
        out = ((T < 0) | (T >= shape)) & ~periodic  # the axes whose faces the link crosses
        ok = out.any(axis=1) & ~(out & ~axes).any(axis=1)  # crosses swapped faces only
        if not ok.any():
            continue
        Xa, Ta = X[ok], np.mod(T[ok], shape)
        rows.append(np.column_stack([np.full(len(Xa), a), Ta, np.full(len(Xa), b), Xa]))
    if not rows:
        return np.zeros((0, 8), np.int64)
    return np.ascontiguousarray(np.concatenate(rows), dtype=np.int64)


def swap_runs(pairs: np.ndarray) -> np.ndarray:
    """int64 (R, 9): the pairs as runs (a, x, y, z, abar, x', y', z', n) of n pairs consecutive in z on
    both sides (the x and y faces' pairs come in runs of ~nz: the swap reads a run's slots as two
    contiguous blocks instead of eight indices a pair; 30 x 30 x 71 column: 0.115 ms a swap by pairs)."""
    if not len(pairs):
        return np.zeros((0, 9), np.int64)
    d = np.diff(pairs, axis=0)
    step = np.array([0, 0, 0, 1, 0, 0, 0, 1])
    new = np.concatenate([[True], np.any(d != step, axis=1)])
    starts = np.flatnonzero(new)
    n = np.diff(np.append(starts, len(pairs)))
    return np.ascontiguousarray(np.column_stack([pairs[starts], n]), dtype=np.int64)


@njit(**ENTRY_OPTIONS)
def swap_slots(f, runs):
    """Exchange the populations of each slot pair of the runs (an involution: the same call undoes
    it)."""
    for r in range(runs.shape[0]):
        a, x, y, z = runs[r, 0], runs[r, 1], runs[r, 2], runs[r, 3]
        b, xb, yb, zb = runs[r, 4], runs[r, 5], runs[r, 6], runs[r, 7]
        fa = f[a, x, y]
        fb = f[b, xb, yb]
        for k in range(runs[r, 8]):
            t = fa[z + k]
            fa[z + k] = fb[zb + k]
            fb[zb + k] = t
