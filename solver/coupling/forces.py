"""Hydrodynamic force and torque on each particle from the PSM momentum exchange (MISSION eq. 12).

The LBM step fills ``exchange`` (M, 3): the momentum given by the fluid to the solid in slot k
during one step (lattice units, = a force since dt = 1). Each slot's exchange is shared among the
particles touching it with the weights of :mod:`solver.coupling.solid_fraction`
(``w_pc = phi_pc / sum_q phi_qc``; 1 for a cell touched once):

    F_p = sum_c w_pc E_c,        T_p = sum_c w_pc (x_c - x_p) x E_c,

with ``x_c - x_p`` the offset of the cell centre from the particle's (image) centre -- the minimum
image on periodic axes, since every image is visited from its own position. The results are
converted to SI (N, N m) with :class:`solver.units.Units` only.

Buoyancy (docs/architecture.md, "Buoyancy: one treatment"): the fluid carries only the excess
pressure; gravity acts on no fluid. A particle at rest in still fluid therefore exchanges no
momentum and feels no hydrodynamic force; its buoyancy is in the DEM's reduced gravity
``(m - rho_f V) g`` and nowhere else.

The kernel is parallel over x-planes and reads the (slot, share, cell) pairs the mapping recorded
(:class:`solver.coupling.solid_fraction.SolidList`): one pass, no sub-sampling again; each (particle,
plane) entry sums its pairs, then each particle its entries, in a fixed order, so the result is the
same for any thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from solver.coupling.solid_fraction import SolidList
from solver.units import Units

__all__ = ["entry_loads", "hydrodynamic_loads", "hydrodynamic_loads_si", "hydrodynamic_loads_reference"]


@njit(cache=True, parallel=True, error_model="numpy")
def _loads(x, ptr, ent_p, ent_ii, ent_off, ent_n, pair_slot, pair_w, pair_j, pair_k, exchange, part_ptr,
           part_ent, part6, force, torque):
    """Pass 1, parallel over x-planes: each (particle, plane) entry sums its (cell, share) pairs into
    ``part6[e]`` (F, T), reading the plane's own slots (a plane's exchange stays in cache); pass 2: each
    particle sums its entries in a fixed order. No geometry again; the same result for any thread count.
    (Parallel over particles instead, each particle reading its pairs plane after plane: 0.88 against
    0.53 ms for 200 000 pairs on 2 threads, measured.) On an entry the offset is
    ``x_c - x_p = (cx, j + y0, k + z0)``, so ``T = (cx, y0, z0) x F + sum_c (0, j, k) x w E_c``: the
    pair loop forms no offset (15 % less time on the paper scene's 1.23 M pairs, measured; the torque
    within 2e-16 of the per-pair form)."""
    nx = ptr.shape[0] - 1
    for i in prange(nx):
        for e in range(ptr[i], ptr[i + 1]):
            p = ent_p[e]
            cx = ent_ii[e] + 0.5 - x[p, 0]
            y0 = 0.5 - x[p, 1]
            z0 = 0.5 - x[p, 2]
            fx = fy = fz = 0.0
            tx = ty = tz = 0.0
            for q in range(ent_off[e], ent_off[e] + ent_n[e]):
                s = np.uintp(pair_slot[q])  # unsigned: no negative-index wrap
                wgt = pair_w[q]
                jj = np.float64(pair_j[q])
                kk = np.float64(pair_k[q])
                ex = wgt * exchange[s, 0]
                ey = wgt * exchange[s, 1]
                ez = wgt * exchange[s, 2]
                fx += ex
                fy += ey
                fz += ez
                tx += jj * ez - kk * ey  # (0, j, k) x w E
                ty += kk * ex
                tz -= jj * ex
            part6[e, 0] = fx
            part6[e, 1] = fy
            part6[e, 2] = fz
            part6[e, 3] = tx + y0 * fz - z0 * fy  # + (cx, y0, z0) x F
            part6[e, 4] = ty + z0 * fx - cx * fz
            part6[e, 5] = tz + cx * fy - y0 * fx
    _entry_sums(part_ptr, part_ent, part6, force, torque)


@njit(cache=True, error_model="numpy")
def _entry_sums(part_ptr, part_ent, part6, force, torque):
    """Pass 2 of :func:`_loads`: each particle sums its entries' (F, T) in a fixed order."""
    for p in range(force.shape[0]):
        f0 = f1 = f2 = t0 = t1 = t2 = 0.0
        for t in range(part_ptr[p], part_ptr[p + 1]):
            e = part_ent[t]
            f0 += part6[e, 0]
            f1 += part6[e, 1]
            f2 += part6[e, 2]
            t0 += part6[e, 3]
            t1 += part6[e, 4]
            t2 += part6[e, 5]
        force[p, 0] = f0
        force[p, 1] = f1
        force[p, 2] = f2
        torque[p, 0] = t0
        torque[p, 1] = t1
        torque[p, 2] = t2


def hydrodynamic_loads(solid: SolidList, exchange: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force (N, 3) and torque (N, 3) on each particle, lattice units, from ``exchange`` (M, 3), float32
    (a float32 lattice's) or float64; the sums are float64."""
    exchange = np.ascontiguousarray(exchange)
    if exchange.dtype not in (np.float32, np.float64):
        exchange = exchange.astype(np.float64)
    if exchange.shape != (solid.n_slots, 3):
        raise ValueError(f"exchange shape {exchange.shape} != ({solid.n_slots}, 3) slots of the solid list")
    n = solid.x.shape[0]
    force = np.empty((n, 3))
    torque = np.empty((n, 3))
    part6 = np.empty((solid.ent_p.shape[0], 6))
    _loads(solid.x, solid.ptr, solid.ent_p, solid.ent_ii, solid.ent_off, solid.ent_n, solid.pair_slot,
           solid.pair_w, solid.pair_j, solid.pair_k, exchange, solid.part_ptr, solid.part_ent, part6, force,
           torque)
    return force, torque


def entry_loads(solid: SolidList, part6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and torque (N, 3) on each particle, lattice units, from the per-entry loads ``part6``
    (E, 6) that an LBM step with the rigid bodies attached filled (``solver.lbm.psm.PSMField.attach_bodies``:
    the first pass of :func:`hydrodynamic_loads`, fused into the step, its sums per vector lane:
    equal to :func:`hydrodynamic_loads` of that step's exchange to round-off)."""
    ne = solid.ent_p.shape[0]
    if part6.shape != (ne, 6) or part6.dtype != np.float64:
        raise ValueError(f"part6 {part6.dtype} {part6.shape} != float64 ({ne}, 6) entries of the solid list")
    n = solid.x.shape[0]
    force = np.empty((n, 3))
    torque = np.empty((n, 3))
    _entry_sums(solid.part_ptr, solid.part_ent, part6, force, torque)
    return force, torque


def hydrodynamic_loads_si(solid: SolidList, exchange: np.ndarray, units: Units):
    """:func:`hydrodynamic_loads` converted to SI: force in N, torque in N m."""
    f, t = hydrodynamic_loads(solid, exchange)
    return units.to_physical(f, "force"), units.to_physical(t, "torque")


def hydrodynamic_loads_reference(solid: SolidList, exchange: np.ndarray):
    """Readable NumPy version of :func:`hydrodynamic_loads` via the (slot, particle, weight) pairs."""
    slot, part, wgt = solid.owner_pairs()
    n = solid.x.shape[0]
    shape = solid.index.shape
    cell = solid.slot_cell[slot]
    ijk = np.stack(np.unravel_index(cell, shape), axis=-1) + 0.5
    off = ijk - solid.x[part]
    for a in range(3):  # the pair's image: the minimum-image offset (boxes are wider than 2 R + 2)
        if solid.periodic[a]:
            off[:, a] -= shape[a] * np.round(off[:, a] / shape[a])
    e = wgt[:, None] * exchange[slot]
    force = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    np.add.at(force, part, e)
    np.add.at(torque, part, np.cross(off, e))
    return force, torque
