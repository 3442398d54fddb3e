"""Solid fraction phi per lattice cell from spheres, and the compact PSM solid list (MISSION eq. 12).

Lattice units throughout (``dx = 1``): cell ``(i, j, k)`` has its centre at ``(i + 1/2, j + 1/2,
k + 1/2)``, the box starts at 0. Two estimates of the fraction of cell ``c`` covered by sphere ``p``
(centre ``x_p``, radius ``R``), selected by ``numerics.solid_fraction``:

* ``"linear"`` -- the paper's linear function of the distance of the cell centre to the sphere centre
  (MISSION, immersed boundary): ``phi = clip(R + 1/2 - |x_c - x_p|, 0, 1)``. Its total over all cells
  exceeds the sphere volume by about ``pi R / 3`` cells (relative ``1 / (4 R^2)``, 1.6% at 8 cells per
  diameter): integrate the ramp over the shell ``R - 1/2 < r < R + 1/2``.
* ``"overlap"`` -- the cell-sphere overlap volume, sub-sampled: the cube's ``x-y`` cross-section
  carries ``n x n`` sample points and the chord of the sphere along ``z`` through each point is
  intersected with the cell exactly, ``phi = (1/n^2) sum_ab |[z_p - h_ab, z_p + h_ab] ∩ [z_c - 1/2,
  z_c + 1/2]|``, ``h_ab = sqrt(R^2 - rho_ab^2)``. The chords depend on the cell's column (row) only,
  so they are computed once per row; a cell covered by every chord is exactly 1, a cell reached by
  none exactly 0, without the sum. Exact along ``z``, midpoint rule across: smooth in the particle
  position, total volume within ~0.1% at 8 cells per diameter.

Cells touched by several particles (contacts, or periodic images of one particle) get **one slot**:
the fractions are summed and capped at 1, ``phi_c = min(sum_p phi_pc, 1)``, and the solid velocity
is fraction-weighted, ``u_s,c = sum_p phi_pc u_p(x_c) / sum_p phi_pc`` with the rigid-body velocity
``u_p(x) = v_p + omega_p x (x - x_p)``. The momentum exchanged in a slot is given back to its owners
in proportion ``w_pc = phi_pc / sum_q phi_qc`` (:mod:`solver.coupling.forces`); the mapping records
every (particle image, cell) pair with its slot, share and cell, so the force sum is one pass over
those pairs. Only cells with phi > 0 get a slot.

Cost is proportional to the cells near particles: each particle visits the rows of its bounding box
that can reach it, and in each row only the z-range its sphere can cover. The kernels are parallel
over x-planes of the lattice (a plane is written by one thread only, so there are no races and the
slot numbering is the same for any thread count): pass 0 bounds the pairs of each (particle, plane)
entry (one square root per row), pass 1 visits each candidate cell once -- phi, plane-local slot
numbers, sums and pairs --, pass 2 moves the slots to their global place. The mapper keeps its work
arrays between steps and resets only the cells of its previous map. Periodic axes wrap; a particle
wider than a periodic box touches a cell through several images, each counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from solver.lbm.psm import LANES, U_S_MAX, RunBuffers, plane_runs_start, run_add, run_close

__all__ = [
    "METHODS",
    "SolidList",
    "SolidMapper",
    "map_solid",
    "phi_cell_reference",
    "solid_fraction_reference",
]

METHODS = {"linear": 0, "overlap": 1}
LINEAR, OVERLAP = 0, 1
# fast-math without reassociation: a reassociated sum may be ordered by the run-time alignment of its
# array, so the same map could differ in the last bit between processes (_phi_row_cell)
NO_REASSOC = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}
DEFAULT_SUBSAMPLES = 4


# --------------------------------------------------------------------------------------- helpers
@njit(cache=True, inline="always")
def _wrap(i, n, periodic):
    """Wrapped index of unwrapped lattice index i, or -1 outside a non-periodic axis."""
    if periodic:
        return i % n
    if i < 0 or i >= n:
        return -1
    return i


@njit(cache=True, inline="always")
def _box(c, r):
    """Unwrapped index range [lo, hi) of cells whose centre may lie within r + 1 of c on one axis."""
    return int(np.floor(c - r - 1.0)), int(np.floor(c + r)) + 2


# ------------------------------------------------------------------------------------- fast kernels
@njit(cache=True)
def _bin_planes(x, r, nx, px):
    """Entries (particle, unwrapped plane ii) as a CSR per wrapped x-plane (``ptr``), particle-ordered
    within a plane, and per particle the list of its entries (``part_ptr``, ``part_ent``)."""
    n = x.shape[0]
    count = np.zeros(nx + 1, dtype=np.int64)
    for p in range(n):
        lo, hi = _box(x[p, 0], r[p])
        for ii in range(lo, hi):
            i = _wrap(ii, nx, px)
            if i >= 0:
                count[i + 1] += 1
    for i in range(nx):
        count[i + 1] += count[i]
    fill = count[:-1].copy()
    ne = count[nx]
    ent_p = np.empty(ne, dtype=np.int64)
    ent_ii = np.empty(ne, dtype=np.int64)
    part_ptr = np.zeros(n + 1, dtype=np.int64)
    part_ent = np.empty(ne, dtype=np.int64)
    q = 0
    for p in range(n):
        lo, hi = _box(x[p, 0], r[p])
        for ii in range(lo, hi):
            i = _wrap(ii, nx, px)
            if i >= 0:
                e = fill[i]
                ent_p[e] = p
                ent_ii[e] = ii
                part_ent[q] = e
                q += 1
                fill[i] += 1
        part_ptr[p + 1] = q
    return count, ent_p, ent_ii, part_ptr, part_ent


@njit(cache=True, inline="always")
def _row_span(method, cx, cy, xz, r, hz_max, nz, periodic):
    """Unwrapped z-index range [lo, hi) of the cells of the row at offset (cx, cy) that may have
    phi > 0, and the wrapped index of ``lo``. ``hz_max``: the row's largest chord half-length (overlap;
    any upper bound gives a superset). Rows without candidates give lo = hi."""
    if method == LINEAR:
        h2 = (r + 0.5) * (r + 0.5) - cx * cx - cy * cy
        if h2 <= 0.0:
            return 0, 0, 0
        h = np.sqrt(h2) - 0.5  # |cz| < h + 1/2
    else:
        if hz_max <= 0.0:
            return 0, 0, 0
        h = hz_max  # |cz| - 1/2 < hz_max
    lo = int(np.floor(xz - 1.0 - h))
    hi = int(np.floor(xz + h)) + 1
    if periodic:
        return lo, hi, lo % nz
    lo = max(lo, 0)
    return lo, max(min(hi, nz), lo), lo


@njit(cache=True, inline="always")
def _row_bound(method, cx, cy, r):
    """An upper bound of the row's chord half-lengths, from the nearest point of the cell prism."""
    if method == LINEAR:
        return 0.0
    ax = max(abs(cx) - 0.5, 0.0)
    ay = max(abs(cy) - 0.5, 0.0)
    h2 = r * r - ax * ax - ay * ay
    return np.sqrt(h2) if h2 > 0.0 else -1.0


@njit(cache=True, inline="always")
def _row_chords(cx, cy, r, sa, sb, hz):
    """Half-lengths of the sphere's chords along z through the n x n sample points (cx + sa[q],
    cy + sb[q]) of the row's cell cross-section (0 where a chord misses: it then covers no cell), and
    their min and max. Flat loops, so that they vectorise."""
    r2 = r * r
    for q in range(hz.shape[0]):
        px = cx + sa[q]
        py = cy + sb[q]
        hz[q] = np.sqrt(max(r2 - (px * px + py * py), 0.0))
    hmin = hz[0]
    hmax = hz[0]
    for q in range(1, hz.shape[0]):
        hmin = min(hmin, hz[q])
        hmax = max(hmax, hz[q])
    return hmin, hmax


def _samples(nsub):
    """Offsets of the n x n sample points from the cell centre across (x, y), a-major."""
    s = (np.arange(nsub) + 0.5) / nsub - 0.5
    return np.repeat(s, nsub), np.tile(s, nsub)


@njit(cache=True, inline="always")
def _phi_row_cell(method, cx, cy, cz, r, hz, hmin, hmax, w2):
    """phi of the cell at offset (cx, cy, cz) from the row's chords (overlap) or the linear ramp.

    Overlap: 1 when every chord covers the cell's z-extent, 0 when none reaches it, otherwise
    ``w2 sum_ab |[-h_ab, h_ab] ∩ [cz - 1/2, cz + 1/2]|`` (w2 = 1/n^2)."""
    if method == LINEAR:
        v = r + 0.5 - np.sqrt(cx * cx + cy * cy + cz * cz)
        return min(max(v, 0.0), 1.0)
    az = abs(cz)
    if az + 0.5 <= hmin:
        return 1.0
    if az - 0.5 >= hmax:
        return 0.0
    lo = cz - 0.5
    hi = cz + 0.5
    # four partial sums in a fixed order (lane q % 4), added pairwise at the end: the same bits in any
    # process. A plain sum under reassociation let the vectoriser pick its order at run time (it
    # peels to the alignment of ``hz``): phi then differed by ~1e-16 between processes, and so, through
    # the shares, did every coupled run (a run with a cold Numba cache against one with a warm cache).
    a0 = a1 = a2 = a3 = 0.0
    nq = hz.shape[0]
    q = 0
    while q + 4 <= nq:
        a0 += max(min(hi, hz[q]) - max(lo, -hz[q]), 0.0)
        a1 += max(min(hi, hz[q + 1]) - max(lo, -hz[q + 1]), 0.0)
        a2 += max(min(hi, hz[q + 2]) - max(lo, -hz[q + 2]), 0.0)
        a3 += max(min(hi, hz[q + 3]) - max(lo, -hz[q + 3]), 0.0)
        q += 4
    while q < nq:
        a0 += max(min(hi, hz[q]) - max(lo, -hz[q]), 0.0)
        q += 1
    return ((a0 + a1) + (a2 + a3)) * w2


@njit(cache=True, parallel=True)
def _count_pairs(x, r, ptr, ent_p, ent_ii, shape, periodic, method, ent_cap):
    """Pass 0: an upper bound of the (particle image, cell) pairs of every entry (one sqrt per row;
    the nearest point of the row's cell prism bounds every sampled chord)."""
    nx, ny, nz = shape
    for i in prange(nx):
        for e in range(ptr[i], ptr[i + 1]):
            p = ent_p[e]
            cx = ent_ii[e] + 0.5 - x[p, 0]
            jlo, jhi = _box(x[p, 1], r[p])
            c = 0
            for jj in range(jlo, jhi):
                if _wrap(jj, ny, periodic[1]) < 0:
                    continue
                cy = jj + 0.5 - x[p, 1]
                klo, khi, _ = _row_span(method, cx, cy, x[p, 2], r[p], _row_bound(method, cx, cy, r[p]),
                                        nz, periodic[2])
                # + 2 cells of margin per row: pass 1 (fastmath) may round a row's reach differently,
                # by far less than a cell, so its span exceeds this one by at most a cell at each end
                c += khi - klo + 2
            ent_cap[e] = c


@njit(cache=True, parallel=True, fastmath=NO_REASSOC)
def _fill_planes(index, x, r, v, w, moving, ptr, ent_p, ent_ii, ent_off, periodic, method, sa, sb,
                 raw, mom, own, jk, nslot, ent_n, pair_slot, pair_w, pair_j, pair_k):
    """Pass 1, parallel over x-planes (plane i is written by one thread only): visit each entry's
    candidate cells once, give new cells a plane-local slot (first-touch order), accumulate
    sum_p phi_pc and sum_p phi_pc u_p(x_c) per slot, and record the (slot, phi_pc, jj, kk) pairs.

    Plane i's slots live in the work buffers from ``ent_off[ptr[i]]`` on (a plane has no more slots
    than pairs); each entry's pairs from ``ent_off[e]`` on, ``ent_n[e]`` of them. A slot's first touch
    stores its sums, later ones add (most cells have one owner: 9 % off the bed's map, same bits).
    ``moving`` False: the particles are at rest (no v, w given), the velocity sums are skipped (the
    coupled step forms u_s inside the LBM step: 9 % off this pass on the bed, measured)."""
    nx, ny, nz = index.shape
    w2 = 1.0 / sa.shape[0]
    for i in prange(nx):
        hz = np.empty(sa.shape[0], dtype=np.float64)
        sbase = ent_off[ptr[i]]
        ns = 0
        for e in range(ptr[i], ptr[i + 1]):
            p = ent_p[e]
            rp = r[p]
            yp = x[p, 1]
            zp = x[p, 2]
            cx = ent_ii[e] + 0.5 - x[p, 0]
            vx, vy, vz = v[p, 0], v[p, 1], v[p, 2]
            wx, wy, wz = w[p, 0], w[p, 1], w[p, 2]
            q = ent_off[e]
            jlo, jhi = _box(yp, rp)
            for jj in range(jlo, jhi):
                j = _wrap(jj, ny, periodic[1])
                if j < 0:
                    continue
                cy = jj + 0.5 - yp
                hmin, hmax = 1.0, 0.0
                if method == OVERLAP:
                    if _row_bound(method, cx, cy, rp) <= 0.0:
                        continue
                    hmin, hmax = _row_chords(cx, cy, rp, sa, sb, hz)
                klo, khi, k = _row_span(method, cx, cy, zp, rp, hmax, nz, periodic[2])
                for kk in range(klo, khi):
                    cz = kk + 0.5 - zp
                    ph = _phi_row_cell(method, cx, cy, cz, rp, hz, hmin, hmax, w2)
                    if ph > 0.0:
                        sl = index[i, j, k]
                        if sl < 0:  # first touch: store (most cells have one owner)
                            sl = ns
                            ns += 1
                            index[i, j, k] = sl
                            t = sbase + sl
                            jk[t] = j * nz + k
                            raw[t] = ph
                            own[t] = 1
                        else:
                            t = sbase + sl
                            raw[t] += ph
                            own[t] += 1
                        if moving:
                            # rigid-body velocity v + omega x (x_c - x_p), weighted by phi
                            mx = ph * (vx + wy * cz - wz * cy)
                            my = ph * (vy + wz * cx - wx * cz)
                            mz = ph * (vz + wx * cy - wy * cx)
                            if own[t] == 1:
                                mom[t, 0] = mx
                                mom[t, 1] = my
                                mom[t, 2] = mz
                            else:
                                mom[t, 0] += mx
                                mom[t, 1] += my
                                mom[t, 2] += mz
                        pair_slot[q] = sl
                        pair_w[q] = ph
                        pair_j[q] = jj
                        pair_k[q] = kk
                        q += 1
                    k += 1
                    if k == nz:
                        k = 0
            ent_n[e] = q - ent_off[e]
        nslot[i] = ns


@njit(cache=True, parallel=True)
def _compact(index_flat, shape, ptr, ent_off, ent_n, nslot, offs, raw, mom, moving, own, jk, pair_slot,
             pair_w, pair_j, pair_k, phi, phi_sum, us, owners, slot_cell, runs, ent_r, meta, rw):
    """Pass 2: plane-local slots to their global place (prefix ``offs``), phi = min(sum, 1), u_s =
    fraction-weighted mean (0 if not ``moving``), pair slot numbers made global and pair phi turned
    into the share w_pc = phi_pc / sum_q phi_qc (exactly 1 for a cell touched once).

    With ``runs``, the same pass over the pairs also cuts them into the LBM step's rigid-body runs
    (``ent_r``, ``meta``, ``rw``: solver.lbm.psm.body_runs's output and rule, the plane cell from
    the slot's ``jk``; the bed's map 0.35 ms faster than the separate pass, measured)."""
    nx, ny, nz = shape
    lanes = rw.shape[1]
    for i in prange(nx):
        sbase = ent_off[ptr[i]]
        off = offs[i]
        for sl in range(nslot[i]):
            t = sbase + sl
            g = off + sl
            c = i * (ny * nz) + jk[t]
            index_flat[c] = g
            slot_cell[g] = c
            s = raw[t]
            phi_sum[g] = s
            phi[g] = min(s, 1.0)
            owners[g] = own[t]
            if moving:
                inv = 1.0 / s
                us[g, 0] = mom[t, 0] * inv
                us[g, 1] = mom[t, 1] * inv
                us[g, 2] = mom[t, 2] * inv
            else:
                us[g, 0] = 0.0
                us[g, 1] = 0.0
                us[g, 2] = 0.0
        r0 = plane_runs_start(ptr, ent_off, i)  # with runs: the plane's packed from here on
        for e in range(ptr[i], ptr[i + 1]):
            q0 = ent_off[e]
            # with runs: a pair starts a run when it is its entry's first, when the run is full, or
            # when it is not the next cell of the previous pair's row (psm.run_add); stored from r0 on
            r, lane = r0 - 1, lanes
            pj = pk = pc = np.int64(-2)
            for q in range(q0, q0 + ent_n[e]):
                sl = pair_slot[q]
                t = sbase + sl
                wq = 1.0 if own[t] == 1 else pair_w[q] / raw[t]
                pair_w[q] = wq
                pair_slot[q] = sl + off
                if runs:
                    c = np.int64(jk[t])
                    j, k = np.int64(pair_j[q]), np.int64(pair_k[q])
                    r, lane = run_add(rw, meta, r, lane, lanes, r0, wq, c, j, k, pj, pk, pc)
                    pj, pk, pc = j, k, c
            if runs:
                run_close(rw, r, lane, lanes, r0)
                ent_r[e, 0] = r0
                ent_r[e, 1] = r + 1
                r0 = r + 1


@njit(cache=True, parallel=True, error_model="numpy")
def _update_velocity(x, v, w, ptr, ent_p, ent_ii, ent_off, ent_n, plane_offs, pair_slot, pair_w, pair_j,
                     pair_k, us):
    """u_s of every slot from new particle velocities on the stored map: ``u_s,c = sum_p w_pc u_p(x_c)``
    with ``u_p(x) = v_p + omega_p x (x - x_p)`` at the mapped centres ``x`` and the shares ``w_pc``.
    Parallel over x-planes: plane i's entries write only plane i's slots (no races, any thread count
    gives the same sums). The coupled step does these sums inside the LBM step instead (generated
    ``aa_step`` with rigid bodies, kernels.body_velocity_plane), in the same order and without fastmath,
    so that the two agree bit for bit (tests/coupling/test_dense_field.py).

    On one entry (particle p, plane ii) u_p is affine in the pair's cell indices (j, k): with
    ``x_c - x_p = (cx, j + y0, k + z0)``, ``u_p = a + (wy k - wz j, -wx k, wx j)`` and ``a`` once per
    entry (reassociated: 30 % less time than the offsets formed per pair, measured; the unsigned slot
    index, which needs no negative-index wrap, another 12 %)."""
    nx = ptr.shape[0] - 1
    for i in prange(nx):
        for g in range(plane_offs[i], plane_offs[i + 1]):
            us[g, 0] = 0.0
            us[g, 1] = 0.0
            us[g, 2] = 0.0
        for e in range(ptr[i], ptr[i + 1]):
            p = ent_p[e]
            cx = ent_ii[e] + 0.5 - x[p, 0]
            y0 = 0.5 - x[p, 1]
            z0 = 0.5 - x[p, 2]
            wx, wy, wz = w[p, 0], w[p, 1], w[p, 2]
            ax = v[p, 0] + wy * z0 - wz * y0
            ay = v[p, 1] + wz * cx - wx * z0
            az = v[p, 2] + wx * y0 - wy * cx
            for q in range(ent_off[e], ent_off[e] + ent_n[e]):
                g = np.uintp(pair_slot[q])
                wt = pair_w[q]
                jj = np.float64(pair_j[q])
                kk = np.float64(pair_k[q])
                us[g, 0] += wt * (ax + wy * kk - wz * jj)
                us[g, 1] += wt * (ay - wx * kk)
                us[g, 2] += wt * (az + wx * jj)


@njit(cache=True)
def _reset(index_flat, slot_cell):
    """Pure fluid again at the cells of the previous map (not the whole lattice)."""
    for s in range(slot_cell.shape[0]):
        index_flat[slot_cell[s]] = -1


class _Buffers:
    """Capacity-managed work and result arrays of a mapper (grown by 1.5x, never shrunk); u_s in
    ``us_dtype`` (the lattice's population dtype: the LBM step reads it once per slot)."""

    def __init__(self, us_dtype=np.float64):
        self.cap = 0
        self.us_dtype = np.dtype(us_dtype)

    def ensure(self, cap: int) -> None:
        if cap <= self.cap:
            return
        cap = max(int(cap * 1.5), 1024)
        self.cap = cap
        self.raw = np.empty(cap)
        self.mom = np.empty((cap, 3))
        self.own = np.empty(cap, dtype=np.int32)
        self.jk = np.empty(cap, dtype=np.int32)
        self.pair_slot = np.empty(cap, dtype=np.int32)
        self.pair_w = np.empty(cap)
        self.pair_j = np.empty(cap, dtype=np.int32)
        self.pair_k = np.empty(cap, dtype=np.int32)
        self.phi = np.empty(cap)
        self.phi_sum = np.empty(cap)
        self.us = np.empty((cap, 3), self.us_dtype)
        self.owners = np.empty(cap, dtype=np.int32)
        self.slot_cell = np.empty(cap, dtype=np.int64)


# ------------------------------------------------------------------------------------------ public
@dataclass
class SolidList:
    """The compact PSM solid list of one step (docs/architecture.md, LBM section), lattice units.

    ``index`` int32 (nx, ny, nz): -1 in pure fluid, else the slot; ``phi`` (M,) = min(sum_p phi_pc, 1);
    ``u_s`` (M, 3) fraction-weighted solid velocity (in the mapper's ``us_dtype``, the lattice's);
    ``phi_sum`` (M,) the uncapped sum; ``owners`` (M,) how many particles (images) touch the slot;
    ``slot_cell`` (M,) flat cell index.

    The (particle image, cell) pairs, for the force sum: entry ``e`` = particle ``ent_p[e]`` on the
    unwrapped x-plane ``ent_ii[e]``; its pairs ``q`` in ``[ent_off[e], ent_off[e] + ent_n[e])`` hold
    the slot ``pair_slot[q]``, the share ``pair_w[q]`` = phi_pc / sum_q phi_qc and the unwrapped cell
    indices ``pair_j[q]``, ``pair_k[q]``; particle p's entries are ``part_ent[part_ptr[p]:part_ptr[p+1]]``.
    ``runs``: the pairs as the LBM step's rigid-body runs, ``(ent_r, meta, w)`` of
    :func:`solver.lbm.psm.body_runs` (a mapper made with ``runs=True``; else None).
    ``x``, ``r`` (lattice) are the state it was built from. Arrays are views of the mapper's buffers:
    the list is valid until the mapper's next ``map``.
    """

    index: np.ndarray
    phi: np.ndarray
    u_s: np.ndarray
    phi_sum: np.ndarray
    owners: np.ndarray
    slot_cell: np.ndarray
    x: np.ndarray
    r: np.ndarray
    periodic: np.ndarray
    method: int
    nsub: int
    ent_p: np.ndarray
    ent_ii: np.ndarray
    ent_off: np.ndarray
    ent_n: np.ndarray
    part_ptr: np.ndarray
    part_ent: np.ndarray
    pair_slot: np.ndarray
    pair_w: np.ndarray
    pair_j: np.ndarray
    pair_k: np.ndarray
    ptr: np.ndarray
    plane_offs: np.ndarray
    runs: tuple | None = None

    @property
    def n_slots(self) -> int:
        return int(self.phi.shape[0])

    def dense_phi(self) -> np.ndarray:
        """phi as a dense (nx, ny, nz) field (0 in pure fluid)."""
        out = np.zeros(self.index.shape)
        mask = self.index >= 0
        out[mask] = self.phi[self.index[mask]]
        return out

    def owner_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(slot, particle, weight) for every (particle image, cell) pair with phi_pc > 0,
        particle-major. ``weight = phi_pc / sum_q phi_qc`` is the share of the slot's momentum exchange
        that goes to particle p; the weights of every slot sum to 1, so distributing an exchange
        conserves momentum exactly."""
        q = _pair_order(self.part_ptr, self.part_ent, self.ent_off, self.ent_n)
        part = np.repeat(self.ent_p[self.part_ent], self.ent_n[self.part_ent])
        return self.pair_slot[q], part, self.pair_w[q]


@njit(cache=True)
def _pair_order(part_ptr, part_ent, ent_off, ent_n):
    total = 0
    for e in part_ent:
        total += ent_n[e]
    out = np.empty(total, dtype=np.int64)
    t = 0
    for e in part_ent:
        for q in range(ent_off[e], ent_off[e] + ent_n[e]):
            out[t] = q
            t += 1
    return out


def _check_surface_speed(v, w, r) -> None:
    """The fastest surface point bounds |u_s| of every slot: refuse what the PSM collision's low-Mach
    equilibrium f^eq(u_s) cannot take (U_S_MAX, lattice units)."""
    if not len(r):
        return
    top = float(np.max(np.linalg.norm(v, axis=1) + np.linalg.norm(w, axis=1) * (r + 1.0)))
    if not top < U_S_MAX:
        raise ValueError(f"particle surface speed {top:.3g} (lattice) reaches the solid velocity limit "
                         f"{U_S_MAX} of the PSM collision: the particles move too fast for this dt; "
                         "reduce the time step (numerics.dt_s) or the velocity scale")


class SolidMapper:
    """Maps spheres to the PSM solid list on a fixed lattice, reusing its index array and buffers.

    Only the cells of the previous map are reset and the work arrays are kept between maps (grown
    when needed), so a step costs O(cells near particles) and allocates O(particles).
    ``method``: ``"linear"`` or ``"overlap"``; ``periodic``: 3 bools; ``subsamples``: n for the
    overlap sub-sampling (n x n chords per cell column); ``radius_offset``: lattice cells added to
    every radius when mapping (a hydrodynamic-radius calibration, Ladd 1994; default 0 = none);
    ``us_dtype``: the dtype of u_s, the lattice's population dtype (computed in float64, stored once);
    ``runs``: also cut each map's pairs into the LBM step's rigid-body runs (``SolidList.runs``, for
    :meth:`solver.lbm.psm.PSMField.attach_bodies`), in the compaction pass.
    """

    def __init__(self, shape, periodic, method: str = "overlap", subsamples: int = DEFAULT_SUBSAMPLES,
                 radius_offset: float = 0.0, us_dtype=np.float64, runs: bool = False):
        if method not in METHODS:
            raise ValueError(f"solid_fraction method={method!r} unknown; use one of {sorted(METHODS)}")
        if int(subsamples) < 1:
            raise ValueError(f"subsamples={subsamples}: need at least 1 sample per axis; use e.g. 4")
        self.shape = tuple(int(s) for s in shape)
        self.periodic = np.asarray(periodic, dtype=np.bool_).reshape(3)
        self.method = METHODS[method]
        self.nsub = int(subsamples)
        self._sa, self._sb = _samples(self.nsub)
        if not (np.isfinite(radius_offset) and abs(radius_offset) < 1.0):
            raise ValueError(f"radius_offset={radius_offset}: a hydrodynamic-radius offset must lie in "
                             "(-1, 1) cells")
        self.radius_offset = float(radius_offset)
        self.index = np.full(self.shape, -1, dtype=np.int32)
        self._index_flat = self.index.reshape(-1)
        us_dtype = np.dtype(us_dtype)
        if us_dtype not in (np.float32, np.float64):
            raise ValueError(f"us_dtype={us_dtype}: use the lattice's float32 or float64")
        self._buf = _Buffers(us_dtype)
        self._buf.ensure(1)
        self._m = 0
        self.runs = bool(runs)
        self._run_buffers = RunBuffers()
        self._no_runs = (np.empty((0, 2), np.int64), np.empty((0, 3), np.int32), np.empty((0, LANES)))

    @property
    def us_dtype(self) -> np.dtype:
        """The dtype of the u_s it stores (the lattice's population dtype)."""
        return self._buf.us_dtype

    def map(self, x, r, v=None, w=None) -> SolidList:
        """Solid list for spheres at ``x`` (N, 3), radius ``r`` (N,), velocity ``v`` (N, 3) and
        angular velocity ``w`` (N, 3), all in lattice units (cell i spans [i, i + 1)).

        The returned list shares ``index`` and its arrays with the mapper: valid until the next ``map``.
        Without ``v`` and ``w`` the spheres are at rest: u_s = 0, and the velocity sums are skipped (the
        coupled step, which forms u_s from the particles' motion inside the LBM step, maps so).
        """
        moving = v is not None or w is not None
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
        n = x.shape[0]
        r = np.ascontiguousarray(r, dtype=np.float64).reshape(n)
        v = np.zeros((n, 3)) if v is None else np.ascontiguousarray(v, dtype=np.float64).reshape(n, 3)
        w = np.zeros((n, 3)) if w is None else np.ascontiguousarray(w, dtype=np.float64).reshape(n, 3)
        for name, a in (("x", x), ("r", r), ("v", v), ("w", w)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"particle {name} holds NaN or Inf; the particle state is corrupt")
        if n and r.min() <= 0:
            raise ValueError(f"particle radius {r.min():g} (lattice) must be positive")
        _check_surface_speed(v, w, r)
        if self.radius_offset:
            r = r + self.radius_offset
        b = self._buf
        _reset(self._index_flat, b.slot_cell[: self._m])  # before the buffers may be replaced
        self._m = 0
        nx = self.shape[0]
        per = self.periodic
        ptr, ent_p, ent_ii, part_ptr, part_ent = _bin_planes(x, r, nx, per[0])
        ne = ent_p.shape[0]
        ent_cap = np.empty(ne, dtype=np.int64)
        _count_pairs(x, r, ptr, ent_p, ent_ii, self.shape, per, self.method, ent_cap)
        ent_off = np.zeros(ne + 1, dtype=np.int64)
        np.cumsum(ent_cap, out=ent_off[1:])
        b.ensure(int(ent_off[-1]))
        nslot = np.empty(nx, dtype=np.int64)
        ent_n = np.empty(ne, dtype=np.int64)
        _fill_planes(self.index, x, r, v, w, moving, ptr, ent_p, ent_ii, ent_off, per, self.method, self._sa,
                     self._sb, b.raw, b.mom, b.own, b.jk, nslot, ent_n, b.pair_slot, b.pair_w, b.pair_j,
                     b.pair_k)
        offs = np.zeros(nx + 1, dtype=np.int64)
        np.cumsum(nslot, out=offs[1:])
        m = int(offs[-1])
        if self.runs:  # a plane's runs packed from its first pair's row on (psm.body_runs)
            meta, rw = self._run_buffers.runs(int(ent_off[ne - 1] + ent_n[ne - 1]) if ne else 0)
            runs = (np.empty((ne, 2), np.int64), meta, rw)
        else:
            runs = None
        _compact(self._index_flat, self.shape, ptr, ent_off, ent_n, nslot, offs, b.raw, b.mom, moving, b.own,
                 b.jk, b.pair_slot, b.pair_w, b.pair_j, b.pair_k, b.phi, b.phi_sum, b.us, b.owners,
                 b.slot_cell, self.runs, *(runs or self._no_runs))
        self._m = m
        return SolidList(self.index, b.phi[:m], b.us[:m], b.phi_sum[:m], b.owners[:m], b.slot_cell[:m],
                         x.copy(), r.copy(), self.periodic, self.method, self.nsub, ent_p, ent_ii, ent_off,
                         ent_n, part_ptr, part_ent, b.pair_slot, b.pair_w, b.pair_j, b.pair_k, ptr, offs,
                         runs)

    @staticmethod
    def check_motion(solid: SolidList, v, w) -> tuple[np.ndarray, np.ndarray]:
        """``v``, ``w`` (N, 3, lattice units) as C-contiguous float64 after the checks a u_s refresh
        makes: finite, and no surface point faster than the PSM collision takes (U_S_MAX)."""
        n = solid.x.shape[0]
        v = np.ascontiguousarray(v, dtype=np.float64).reshape(n, 3)
        w = np.ascontiguousarray(w, dtype=np.float64).reshape(n, 3)
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
            raise ValueError("particle v or w holds NaN or Inf; the particle state is corrupt")
        _check_surface_speed(v, w, solid.r)
        return v, w

    def update_velocity(self, solid: SolidList, v, w) -> None:
        """Refresh ``solid.u_s`` in place from new particle velocities ``v``, ``w`` (N, 3, lattice units)
        on the geometry of the last :meth:`map` (phi, slots and shares unchanged): a rigid sphere's cells
        depend on its position only, so between re-maps only u_s changes. Cost: one pass over the pairs.
        """
        v, w = self.check_motion(solid, v, w)
        _update_velocity(solid.x, v, w, solid.ptr, solid.ent_p, solid.ent_ii, solid.ent_off, solid.ent_n,
                         solid.plane_offs, solid.pair_slot, solid.pair_w, solid.pair_j, solid.pair_k,
                         solid.u_s)


def map_solid(shape, periodic, x, r, v=None, w=None, method="overlap", subsamples=DEFAULT_SUBSAMPLES,
              radius_offset=0.0):
    """One-off :meth:`SolidMapper.map` on a fresh lattice."""
    return SolidMapper(shape, periodic, method, subsamples, radius_offset).map(x, r, v, w)


# ------------------------------------------------------------------------------- NumPy reference
def phi_cell_reference(method: str, c: np.ndarray, r: float, nsub: int = DEFAULT_SUBSAMPLES) -> np.ndarray:
    """phi of unit cells at offsets ``c`` (..., 3) from a sphere centre (readable NumPy version)."""
    c = np.asarray(c, dtype=np.float64)
    if method == "linear":
        return np.clip(r + 0.5 - np.linalg.norm(c, axis=-1), 0.0, 1.0)
    near = np.linalg.norm(np.maximum(np.abs(c) - 0.5, 0.0), axis=-1)
    far = np.linalg.norm(np.abs(c) + 0.5, axis=-1)
    s = (np.arange(nsub) + 0.5) / nsub - 0.5
    px = c[..., 0, None, None] + s[:, None]
    py = c[..., 1, None, None] + s[None, :]
    hz = np.sqrt(np.maximum(r * r - px**2 - py**2, 0.0))
    lo = np.maximum(c[..., 2, None, None] - 0.5, -hz)
    hi = np.minimum(c[..., 2, None, None] + 0.5, hz)
    chord = np.clip(hi - lo, 0.0, None).mean(axis=(-2, -1))
    return np.where(far <= r, 1.0, np.where(near >= r, 0.0, chord))


def solid_fraction_reference(shape, periodic, x, r, v=None, w=None, method="overlap",
                             nsub=DEFAULT_SUBSAMPLES):
    """Dense reference: ``phi`` (nx, ny, nz), ``u_s`` (nx, ny, nz, 3), ``pairs`` per particle.

    ``pairs[p]`` = (flat cell indices, phi_pc, offsets x_c - x_p) of every image of p.
    """
    shape = tuple(shape)
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    n = len(x)
    v = np.zeros((n, 3)) if v is None else np.asarray(v, dtype=np.float64).reshape(n, 3)
    w = np.zeros((n, 3)) if w is None else np.asarray(w, dtype=np.float64).reshape(n, 3)
    raw = np.zeros(shape)
    mom = np.zeros(shape + (3,))
    pairs = []
    for p in range(n):
        ranges = [np.arange(np.floor(x[p, a] - r[p] - 1), np.floor(x[p, a] + r[p]) + 2).astype(int)
                  for a in range(3)]
        g = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1).reshape(-1, 3)
        c = g + 0.5 - x[p]
        wrapped = g.copy()
        ok = np.ones(len(g), dtype=bool)
        for a in range(3):
            if periodic[a]:
                wrapped[:, a] %= shape[a]
            else:
                ok &= (g[:, a] >= 0) & (g[:, a] < shape[a])
        ph = phi_cell_reference(method, c, r[p], nsub)
        keep = ok & (ph > 0)
        flat = np.ravel_multi_index(tuple(wrapped[keep].T), shape)
        np.add.at(raw.reshape(-1), flat, ph[keep])
        up = v[p] + np.cross(w[p], c[keep])
        np.add.at(mom.reshape(-1, 3), flat, ph[keep, None] * up)
        pairs.append((flat, ph[keep], c[keep]))
    with np.errstate(invalid="ignore", divide="ignore"):
        u_s = np.where(raw[..., None] > 0, mom / raw[..., None], 0.0)
    return np.minimum(raw, 1.0), u_s, raw, pairs
