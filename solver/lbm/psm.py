"""Partially saturated cells (MISSION eq. 12; Noble & Torczynski 1998): weightings, the solid list and
the plane-ordered form the kernels read.

Each cell holding solid gets a weight ``B`` in [0, 1] and the solid velocity ``u_s``. The collided
populations are blended, per direction ``a``:

    f_a^out = (1 - B) f_a^fluid + B f_a^solid,

where ``f^fluid`` is the ordinary BGK/TRT post-collision state (forcing included), and

* ``"paper"``: ``B = phi`` and ``f_a^solid = f_a^eq(rho, u_s)`` -- exactly MISSION eq. 12;
* ``"noble_torczynski"``: ``B = phi (tau - 1/2) / ((1 - phi) + (tau - 1/2))`` and
  ``f_a^solid = f_a^eq(rho, u_s) + [f_abar - f_abar^eq(rho, u)]`` (bounce-back of the
  non-equilibrium part), which is algebraically the Noble-Torczynski collision
  ``f_a - (1 - B)(f_a - f_a^eq)/tau + B Omega_a^s``.

The momentum given by the fluid to the solid in that cell during the step is
``exchange = B sum_a c_a (f_a^fluid - f_a^solid)`` (lattice units; = the hydrodynamic force on the
solid, dt = 1). With a body force, the fluid part of a solid cell receives the force weighted by
``1 - B``; the rest appears in the exchange.

Two forms of the same data. :class:`Solid` is the compact list a user or a test builds (slot k of
each solid cell: phi, u_s, exchange, in any order). :class:`PSMField` is what the LBM kernels read:
the slots ordered by x-plane with B per slot, also kept per plane in the kernels' form (B and a bit
per cell, made when a list is attached), so that each plane of a step copies its own slots' u_s into
plane buffers in cache, in slot order, and their exchange back (the mapper's list is in that order:
the coupling attaches it after each map). Until session 11 the kernel gathered the slots cell by
cell through the index and scattered the exchange back the same way: on a packed bed with solid in
84% of the cells that was half of the PSM step (60^3, 2 threads). :meth:`solver.lbm.fluid.Fluid.step`
given a :class:`Solid` orders it into a field of its own.

Rigid bodies (:meth:`PSMField.attach_bodies`, the coupling's path): when the slots are the cells of
rigid spheres, given with the mapper's (particle, cell) pairs and shares, the step forms u_s in its
plane buffers from the particles' velocities and spins and sums each (particle, plane) entry's force
and torque from the exchange in cache; the slots' u_s and exchange arrays are then neither read nor
written (the separate u_s refresh and force sum had read the pairs and the slot arrays twice more
per step: solid_fraction._update_velocity, whose sums it does in the same order, and forces._loads,
whose sums it does per vector lane; the pairs as fixed-width runs, :func:`body_runs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from solver.lbm.kernels import LANES  # the rigid-body passes' run width

WEIGHTINGS = ("paper", "noble_torczynski")
U_S_MAX = 0.3  # lattice units: a solid faster than this breaks the low-Mach expansion of f^eq(u_s)


def weight(phi: np.ndarray, tau: float, weighting: str) -> np.ndarray:
    """The PSM weight B(phi) of a weighting (see module docstring)."""
    phi = np.asarray(phi, dtype=np.float64)
    if weighting == "paper":
        return phi.copy()
    if weighting == "noble_torczynski":
        t = tau - 0.5
        return phi * t / ((1.0 - phi) + t)
    raise ValueError(f"weighting={weighting!r} unknown; use one of {WEIGHTINGS}")


@njit(cache=True, inline="always")
def _weight_of(f, t, noble_torczynski):
    """B of one phi (float64; ``t`` = tau - 1/2): :func:`weight`'s operations."""
    return f * t / ((1.0 - f) + t) if noble_torczynski else f


@njit(cache=True)
def plane_arrays(phi, tau, noble_torczynski, plane_offs, slot_cell, weight, pb, pbits):
    """B of a slot list, per slot and in the kernels' per-plane form, in one pass: ``weight[g]`` =
    :func:`weight` of ``phi[g]``, computed in float64 by the same operations and rounded once to the
    population dtype (the same values as ``weight(...).astype(dtype)``: tested), without NumPy's
    temporaries (0.57 ms a map of the coupled bench's bed, measured); ``pb[x, c]`` = that B for the
    slot at cell c of plane x (flat y nz + z) and bit c of ``pbits[x]`` set (word c // 64, bit
    c % 64). pb and pbits must be zero elsewhere (:meth:`PSMField.attach_slots` clears the planes of
    the last list before). ``slot_cell`` in flat lattice cells, plane x's slots at plane_offs[x] ..
    plane_offs[x + 1]. Returns -1, or the first slot whose cell is not in its plane (nothing is
    written for it or after it: the caller clears and refuses the list)."""
    npl = pb.shape[1] - LANES
    t = tau - 0.5
    u1, u6, u63, un = np.uint64(1), np.uint64(6), np.uint64(63), np.uint64(npl)
    for x in range(plane_offs.shape[0] - 1):
        base = x * npl
        for g in range(plane_offs[x], plane_offs[x + 1]):
            weight[g] = _weight_of(phi[g], t, noble_torczynski)
            c = np.uint64(slot_cell[g] - base)  # a cell below the plane wraps to a huge c
            if c >= un:
                return g
            pb[x, c] = weight[g]
            pbits[x, c >> u6] |= u1 << (c & u63)
    return -1


@njit(cache=True)
def _first_violation(index, phi, velocity, umax):
    """0 if the solid list is valid, else the code of the first rule broken (see Solid.validate):
    1 index out of [-1, M - 1]; 2 phi not finite or outside [0, 1]; 3 u_s not finite or |u_s| >= umax."""
    m = phi.shape[0]
    flat = index.reshape(-1)
    for c in range(flat.shape[0]):
        if flat[c] < -1 or flat[c] >= m:
            return 1
    for k in range(m):
        if not (phi[k] >= 0.0 and phi[k] <= 1.0):
            return 2
        for a in range(3):
            v = velocity[k, a]
            if not (abs(v) < umax):
                return 3
    return 0


@dataclass
class Solid:
    """Compact solid list for one step (architecture.md, LBM section).

    ``index`` int32 (nx, ny, nz): -1 in pure fluid, else the slot k of that cell (each slot belongs
    to exactly one cell); ``phi`` (M,) solid fraction; ``velocity`` (M, 3) solid velocity u_s;
    ``exchange`` (M, 3) float64, filled by the step with the momentum from fluid to solid.
    """

    index: np.ndarray
    phi: np.ndarray
    velocity: np.ndarray
    exchange: np.ndarray | None = None

    def __post_init__(self):
        self.index = np.ascontiguousarray(self.index, dtype=np.int32)
        self.phi = np.ascontiguousarray(self.phi, dtype=np.float64).reshape(-1)
        m = self.phi.shape[0]
        self.velocity = np.ascontiguousarray(self.velocity, dtype=np.float64).reshape(m, 3)
        if self.exchange is None:
            self.exchange = np.zeros((m, 3), dtype=np.float64)

    def validate(self, shape) -> None:
        m = self.phi.shape[0]
        if self.index.shape != tuple(shape):
            raise ValueError(f"solid index shape {self.index.shape} != lattice shape {tuple(shape)}")
        if self.exchange.shape != (m, 3) or self.exchange.dtype != np.float64:
            raise ValueError(f"solid exchange must be float64 of shape ({m}, 3), got {self.exchange.shape}")
        if not self.exchange.flags.c_contiguous:
            raise ValueError("solid exchange must be C-contiguous (it is filled in place)")
        code = _first_violation(self.index, self.phi, self.velocity, U_S_MAX)
        if code == 1:
            raise ValueError(f"solid index values must lie in [-1, {m - 1}] (M = {m} slots)")
        if code == 2:
            raise ValueError("solid phi must lie in [0, 1]")
        if code == 3:
            raise ValueError(f"solid velocity must be finite and below {U_S_MAX} in lattice units (low Mach)")


def as_solid(solid) -> Solid | None:
    """Accept a Solid, a tuple ``(index, phi, u_s[, exchange])`` or None."""
    if solid is None or isinstance(solid, Solid):
        return solid
    return Solid(*solid)


def plane_order(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The solid cells of ``index`` (int32 (nx, ny, nz)) in x-plane order, the order a
    :class:`PSMField` takes: (plane_offs (nx + 1,), slot_cell (M,) the flat cells in C order, the
    index's slot at each), all int64."""
    flat = index.reshape(-1)
    cells = np.flatnonzero(flat >= 0).astype(np.int64)
    npl = index.shape[1] * index.shape[2]
    offs = np.searchsorted(cells, np.arange(index.shape[0] + 1, dtype=np.int64) * npl).astype(np.int64)
    return offs, cells, flat[cells].astype(np.int64)


@njit(cache=True, inline="always")
def plane_runs_start(ptr, ent_off, i):
    """The row where plane i's runs start: its first entry's first pair's (0 for a plane without
    entries). Packed from there, the step's rigid-body passes read a plane's runs as one stream: with
    each entry's runs at its own first pair's row instead, the rows between them unused (~90 % on the
    paper's bed), those passes took 7.1 against 3.5 ms a step on the paper's bed (1 thread, measured)."""
    return ent_off[ptr[i]] if ptr[i] < ptr[i + 1] else np.int64(0)


@njit(cache=True, inline="always")
def run_add(w, meta, r, lane, lanes, r0, wq, c, j, k, pj, pk, pc):
    """One pair (share ``wq`` at plane cell ``c`` of row (j, k)) into the runs of its entry, whose runs
    are stored from row ``r0`` of ``w`` and ``meta`` (:func:`plane_runs_start`); (r, lane) the current
    run and its next lane (an entry starts at r = r0 - 1, lane = lanes). The pair starts a run when
    the run is full (or none is open) or when it is not the next cell of the previous pair's row (pj,
    pk, pc): another row, a z gap, the periodic wrap of z. Returns the new (r, lane)."""
    if lane == lanes or j != pj or k != pk + 1 or c != pc + 1:
        if r >= r0:
            for t in range(lane, lanes):  # the previous run's padding
                w[r, t] = 0.0
        r += 1
        lane = 0
        meta[r, 0] = c
        meta[r, 1] = j
        meta[r, 2] = k
    w[r, lane] = wq
    return r, lane + 1


@njit(cache=True, inline="always")
def run_close(w, r, lane, lanes, r0):
    """Pad an entry's last run (if it has one) with share 0 after ``run_add``."""
    if r >= r0:
        for t in range(lane, lanes):
            w[r, t] = 0.0


@njit(cache=True, parallel=True)
def _runs(ptr, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k, slot_cell, npl, ent_r, meta, w, bad):
    """body_runs in one pass, parallel over x-planes. A pair starts a run when it is its entry's first,
    when the run is full, or when it is not the next cell of the previous pair's row (another row, a
    z gap, the periodic wrap of z). A plane's runs are packed, entry after entry, from the row of its
    first entry's first pair on (:func:`plane_runs_start`; an entry has no more runs than pairs, so a
    plane's runs stay inside its own pairs' rows), so no plane waits for another's count. Per plane,
    ``bad`` gets the first entry with a pair outside the plane (else the number of entries)."""
    nx = ptr.shape[0] - 1
    ne = ent_n.shape[0]
    for i in prange(nx):
        base = i * npl
        bad[i] = ne
        r0 = plane_runs_start(ptr, ent_off, i)
        for e in range(ptr[i], ptr[i + 1]):
            q0 = ent_off[e]
            r, lane = r0 - 1, LANES
            pj = pk = pc = np.int64(-2)
            for q in range(q0, q0 + ent_n[e]):
                c = slot_cell[pair_slot[q]] - base
                if c < 0 or c >= npl:
                    bad[i] = min(bad[i], e)
                    c = 0
                j, k = np.int64(pair_j[q]), np.int64(pair_k[q])
                r, lane = run_add(w, meta, r, lane, LANES, r0, pair_w[q], c, j, k, pj, pk, pc)
                pj, pk, pc = j, k, c
            run_close(w, r, lane, LANES, r0)
            ent_r[e, 0] = r0
            ent_r[e, 1] = r + 1
            r0 = r + 1


@njit(cache=True)
def _first_run_outside(ent_r, meta, npl):
    """The first entry with a run outside the rows of ``meta`` or starting outside the plane's
    ``npl`` cells (the step's plane buffers hold npl + LANES), else -1 (~0.1 ms on the bed's 34 000
    runs: a parallel pass saved 20 us of it, measured)."""
    for e in range(ent_r.shape[0]):
        if ent_r[e, 0] < 0 or ent_r[e, 1] < ent_r[e, 0] or ent_r[e, 1] > meta.shape[0]:
            return e
        for r in range(ent_r[e, 0], ent_r[e, 1]):
            if meta[r, 0] < 0 or meta[r, 0] >= npl:
                return e
    return -1


class RunBuffers:
    """The output arrays of :func:`body_runs`, kept between maps and grown as needed (fresh arrays of a
    few MB at every map cost their page faults: the bed's runs took 2.5 ms a map in the coupled step
    against 1.1 ms on warm arrays, measured)."""

    def __init__(self):
        self.meta = np.empty((0, 3), np.int32)
        self.w = np.empty((0, LANES))

    def runs(self, n: int):
        """meta (>= n, 3) and w (>= n, LANES)."""
        if self.meta.shape[0] < n:
            m = n + n // 4
            self.meta, self.w = np.empty((m, 3), np.int32), np.empty((m, LANES))
        return self.meta, self.w


def body_runs(ptr, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k, slot_cell, npl, buffers=None):
    """The rigid bodies' pairs as the LBM step reads them: runs of up to LANES consecutive cells of one
    row of a plane. Entry e's runs are ``ent_r[e, 0] .. ent_r[e, 1]``; run r covers the plane cells
    ``meta[r, 0] + t`` (y nz + z) at the unwrapped indices ``(meta[r, 1], meta[r, 2] + t)`` with the
    shares ``w[r, t]``, t < LANES, the lanes past the run's pairs padded with share 0 (so a run is one
    fixed-width vector: the cells of a row are consecutive, the shares contiguous); a plane's
    entries' runs follow each other (:func:`plane_runs_start`). Returns (ent_r, meta, w, bad): ``bad``
    the first entry whose pair lies outside the entry's plane, else -1. ``buffers``
    (:class:`RunBuffers`) holds meta and w between calls (rows between planes' runs are unused).
    One pass (two, with a prefix sum of the runs between them, took ~2x as long)."""
    buffers = RunBuffers() if buffers is None else buffers
    ne = int(ent_n.shape[0])
    nx = int(ptr.shape[0]) - 1
    extent = int(ent_off[ne - 1] + ent_n[ne - 1]) if ne else 0
    meta, w = buffers.runs(extent)
    ent_r = np.empty((ne, 2), np.int64)
    bad = np.empty(max(nx, 1), np.int64)
    bad[:] = ne
    _runs(ptr, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k, slot_cell, npl, ent_r, meta, w, bad)
    first_bad = int(bad.min())
    return ent_r, meta, w, (first_bad if first_bad < ne else -1)


class PSMField:
    """The partially saturated cells as the LBM kernels read them: a slot list ordered by x-plane.

    ``index`` int32 (nx, ny, nz): -1 in pure fluid, else the cell's slot; plane x's slots are
    ``plane_offs[x] .. plane_offs[x + 1]`` (``plane_offs`` (nx + 1,) int64), slot g at the flat cell
    ``slot_cell[g]`` = (x ny + y) nz + z of plane x; ``weight`` (M,) B in the population dtype
    (computed from phi when attached); ``u_s`` (M, 3) and ``exchange`` (M, 3) (the momentum fluid ->
    solid of the last step), used in place, also in the population dtype: a step reads and writes
    them once per slot, and in float32 that is 28 instead of 52 bytes a slot (the LBM step of the
    coupled benchmark's packed bed, 60^3 with 84 % of the cells in slots, 7-13 % faster, measured in
    one process against float64 slot arrays). The kernels read B per plane from ``plane_weight``
    (nx, ny nz + LANES), B at the slots' cells and zero elsewhere, and which cells hold a slot from
    ``plane_bits`` (nx, ny nz // 64 + 2) uint64, one bit a cell (:func:`plane_arrays`); both made
    once per slot list by :meth:`attach_slots` (one scalar field: 1/Q of the population array), so a
    plane's fluid cells blend with B = 0. Each plane of a step copies its slots' u_s into a plane
    buffer that stays in cache, collides, and copies the exchange back (generated ``aa_step``).

    Made by :meth:`solver.lbm.fluid.Fluid.psm_field` (which knows the weighting); ``index`` may be
    shared with a mapper that rewrites it in place
    (:class:`solver.coupling.solid_fraction.SolidMapper`): :meth:`attach_slots` its list after each
    map."""

    def __init__(self, shape, dtype, noble_torczynski: bool, tau: float, index=None):
        self.shape = tuple(int(n) for n in shape)
        if index is None:
            index = np.full(self.shape, -1, dtype=np.int32)
        if index.shape != self.shape or index.dtype != np.int32 or not index.flags.c_contiguous:
            raise ValueError(f"PSM field index must be C-contiguous int32 of shape {self.shape}, got "
                             f"{index.dtype} {index.shape}")
        self.index = index
        self.dtype = np.dtype(dtype)
        nx, npl = self.shape[0], self.shape[1] * self.shape[2]
        # B and the solid bits per plane (kernel form, plane_arrays); planes_used: the planes of the
        # attached list, cleared before the next list is filled in
        self.plane_weight = np.zeros((nx, npl + LANES), self.dtype)
        self.plane_bits = np.zeros((nx, npl // 64 + 2), np.uint64)
        self._planes_used = np.zeros(nx, np.bool_)
        self.weighting = "noble_torczynski" if noble_torczynski else "paper"
        self.tau = float(tau)
        self._run_buffers = RunBuffers()  # the rigid bodies' runs (body_runs), kept between maps
        self._weight = np.empty(0, self.dtype)
        self.attach_slots(np.zeros(self.shape[0] + 1, np.int64), np.zeros(0, np.int64), np.zeros(0),
                          np.zeros((0, 3), self.dtype), np.zeros((0, 3), self.dtype))

    def attach_slots(self, plane_offs, slot_cell, phi, u_s, exchange) -> None:
        """Take a plane-ordered slot list (the mapper's ``SolidList``: ``plane_offs``, ``slot_cell``,
        ``phi``, ``u_s``, and an exchange buffer); B(phi) is computed here, u_s and the exchange (both
        in the population dtype) are used in place (a refresh of u_s between maps reaches the next
        step)."""
        m = int(slot_cell.shape[0])
        checks = (("plane_offs", plane_offs, np.int64, (self.shape[0] + 1,)),
                  ("slot_cell", slot_cell, np.int64, (m,)), ("phi", phi, np.float64, (m,)),
                  ("u_s", u_s, self.dtype, (m, 3)), ("exchange", exchange, self.dtype, (m, 3)))
        for name, a, dt, shape in checks:
            if a.dtype != dt or a.shape != shape or not a.flags.c_contiguous:
                raise ValueError(f"attach_slots: {name} must be C-contiguous {np.dtype(dt)} {shape}, got "
                                 f"{a.dtype} {a.shape}")
        if plane_offs[0] != 0 or plane_offs[-1] != m or np.any(np.diff(plane_offs) < 0):
            raise ValueError(f"attach_slots: plane_offs must rise from 0 to the {m} slots, got "
                             f"{plane_offs[0]} ... {plane_offs[-1]}")
        self.plane_offs, self.slot_cell, self.u_s, self.exchange = plane_offs, slot_cell, u_s, exchange
        if self._weight.shape[0] < m:  # B per slot, kept between maps
            self._weight = np.empty(m + m // 4, self.dtype)
        self.weight = self._weight[:m]
        used = self._planes_used
        self.plane_weight[used] = 0  # the last list's planes (its arrays may be rewritten by now)
        self.plane_bits[used] = 0
        used[:] = plane_offs[1:] > plane_offs[:-1]
        bad = plane_arrays(phi, self.tau, self.weighting == "noble_torczynski", plane_offs, slot_cell,
                           self.weight, self.plane_weight, self.plane_bits)
        if bad >= 0:  # the kernels would read and write outside the plane: refuse the list, keep none
            x = int(np.searchsorted(plane_offs, bad, side="right")) - 1
            self.attach_slots(np.zeros(self.shape[0] + 1, np.int64), np.zeros(0, np.int64), np.zeros(0),
                              np.zeros((0, 3), self.dtype), np.zeros((0, 3), self.dtype))
            npl = self.shape[1] * self.shape[2]
            raise ValueError(f"attach_slots: slot {bad} is listed in plane x = {x} (plane_offs) but its cell "
                             f"slot_cell[{bad}] = {int(slot_cell[bad])} lies outside that plane's cells "
                             f"{x * npl} .. {(x + 1) * npl - 1}; order the slots by x-plane "
                             "(psm.plane_order gives plane_offs and slot_cell from an index)")
        self.bodies = None  # a new slot list: its rigid bodies (if any) attached again after it

    def attach_bodies(self, x, v, w, ptr, ent_p, ent_ii, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k,
                      part6, runs=None) -> None:
        """The attached slots are cells of rigid spheres (module docstring): ``x`` (N, 3) the centres
        the slots were mapped from, ``v``, ``w`` (N, 3) velocity and spin, all lattice units and read
        at each step (update them in place); the mapper's entries and pairs for these slots
        (``solver.coupling.solid_fraction.SolidList``: ``ptr`` its entries per x-plane, ``pair_slot``
        into these slots); ``part6`` (E, 6) float64, filled by each step with every entry's force
        and torque on its particle (lattice units, torque about the mapped centre). The slots' u_s
        and exchange are then unused until :meth:`attach_slots` detaches the bodies. The pairs are
        cut here into the runs the step reads (:func:`body_runs`); a pair whose slot is not in its
        entry's plane is an error. ``runs``: those runs already cut, ``(ent_r, meta, w)`` (the
        mapper's, ``SolidList.runs`` of the same map: the cut is then skipped; checked here only for
        runs inside the plane buffers)."""
        nx = self.shape[0]
        ne = int(ent_p.shape[0])
        n = int(x.shape[0]) if x.ndim == 2 else -1
        checks = (("x", x, np.float64, (n, 3)), ("v", v, np.float64, (n, 3)), ("w", w, np.float64, (n, 3)),
                  ("ptr", ptr, np.int64, (nx + 1,)), ("ent_p", ent_p, np.int64, (ne,)),
                  ("ent_ii", ent_ii, np.int64, (ne,)), ("ent_off", ent_off, np.int64, None),
                  ("ent_n", ent_n, np.int64, (ne,)), ("pair_slot", pair_slot, np.int32, None),
                  ("pair_w", pair_w, np.float64, None), ("pair_j", pair_j, np.int32, None),
                  ("pair_k", pair_k, np.int32, None), ("part6", part6, np.float64, (ne, 6)))
        for name, a, dt, shape in checks:
            if (a.dtype != dt or (shape is not None and a.shape != shape) or not a.flags.c_contiguous
                    or a.ndim != (1 if shape is None else len(shape))):
                raise ValueError(f"attach_bodies: {name} must be C-contiguous {np.dtype(dt)} "
                                 f"{shape or '1-d'}, got {a.dtype} {a.shape}")
        if ptr[0] != 0 or ptr[-1] != ne:
            raise ValueError(f"attach_bodies: ptr must rise from 0 to the {ne} entries")
        # the pairs' extent (an entry's pairs start at ent_off[e], with gaps between entries); their
        # slots are the mapper's for the attached list, not checked one by one here
        npairs = int((ent_off[:ne] + ent_n).max()) if ne else 0
        if ent_off.shape[0] < ne or min(pair_slot.shape[0], pair_w.shape[0], pair_j.shape[0],
                                        pair_k.shape[0]) < npairs:
            raise ValueError(f"attach_bodies: the pair arrays hold fewer than the entries' {npairs} pairs "
                             f"(or ent_off fewer than the {ne} entries)")
        npl = self.shape[1] * self.shape[2]
        if npl >= 2**31 - LANES:
            raise ValueError(f"attach_bodies: {npl} cells a plane do not fit the runs' int32 cells")
        if runs is None:
            ent_r, meta, rw, bad = body_runs(ptr, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k,
                                             self.slot_cell, npl, self._run_buffers)
        else:
            ent_r, meta, rw = runs
            for name, a, dt, cols in (("ent_r", ent_r, np.int64, 2), ("meta", meta, np.int32, 3),
                                      ("w", rw, np.float64, LANES)):
                if a.dtype != dt or a.ndim != 2 or a.shape[1] != cols or not a.flags.c_contiguous:
                    raise ValueError(f"attach_bodies: runs' {name} must be C-contiguous {np.dtype(dt)} "
                                     f"(n, {cols}), got {a.dtype} {a.shape}")
            if ent_r.shape[0] != ne or meta.shape[0] != rw.shape[0]:
                raise ValueError(f"attach_bodies: runs for {ent_r.shape[0]} entries, {meta.shape[0]} / "
                                 f"{rw.shape[0]} rows of meta / w; the slot list has {ne} entries")
            bad = _first_run_outside(ent_r, meta, npl)
        if bad >= 0:
            raise ValueError(f"attach_bodies: entry {bad} (particle {ent_p[bad]}) has a pair whose slot is "
                             "not a cell of its plane; attach the mapper's slot list (attach_slots) first")
        self.bodies = (x, v, w, ptr, ent_p, ent_ii, ent_r, meta, rw, part6)

    @property
    def n_slots(self) -> int:
        return int(self.slot_cell.shape[0])
