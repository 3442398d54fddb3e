"""``Fluid``: the lattice Boltzmann fluid, in place (AA pattern), lattice units (dx = dt = 1, rho0 = 1).

Example::

    fl = Fluid((64, 64, 64), stencil="D3Q19", collision="TRT", tau=0.6, precision="float32",
               faces={"z-": ("pressure", 1.01), "z+": ("pressure", 0.99),
                      "x-": ("wall", (0, 0, 0)), "x+": ("wall", (0, 0, 0))})
    fl.step(10, solid=(solid_index, phi, u_s, exchange))   # exchange summed over the 10 steps
    rho, u = fl.density(), fl.velocity()

    field = fl.psm_field(index)            # the form the kernels read (psm.PSMField), kept by a
    field.attach_slots(plane_offs, slot_cell, phi, u_s, exchange)   # caller that steps often
    fl.step(1, solid=field)                # exchange: this step's momentum fluid -> solid
"""

from __future__ import annotations

import importlib
import threading
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from solver.lbm import codegen, kernels, wall_swaps
from solver.lbm.collision import omega_minus
from solver.lbm.equilibrium import equilibrium
from solver.lbm.faces import FACE_NAMES, PERIODIC, PRESSURE, parse_faces
from solver.lbm.psm import WEIGHTINGS, PSMField, as_solid, plane_order
from solver.lbm.velocity_sets import velocity_set

COLLISIONS = ("BGK", "TRT")
PRECISIONS = {"float32": np.float32, "float64": np.float64}
_NO_INDEX = np.full((1, 1, 1), -1, np.int32)  # check_state without a solid list (has_solid False)
_NO_PHI = np.zeros(1)
SERIAL_BELOW_CELLS = 1 << 15  # smaller lattices step on one thread: a parallel launch costs more

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def slab_bounds(nx: int, n: int) -> list[int]:
    """Plane bounds of n contiguous, near-equal slabs of nx planes (Numba's static prange split)."""
    return [nx * k // n for k in range(n + 1)]


def run_slabs(kernel, nx: int, n: int, *args) -> None:
    """``kernel(x0, x1, *args)`` on n contiguous slabs of the nx planes at once: slab 0 on this
    thread, the others on pool threads (the generated ``aa_step`` is serial and releases the GIL).
    Each plane reads exactly the memory it writes, so the split changes nothing in the result.
    n is Numba's thread count (``numba.set_num_threads``, which the Snakemake rules set from
    ``threads:``), so the LBM uses as many cores as the prange kernels do."""
    global _POOL
    n = max(1, min(int(n), nx))
    b = slab_bounds(nx, n)
    if n == 1:
        kernel(np.int64(0), np.int64(nx), *args)
        return
    with _POOL_LOCK:
        if _POOL is None or _POOL._max_workers < n - 1:
            _POOL = ThreadPoolExecutor(max_workers=n - 1, thread_name_prefix="lbm-slab")
        pool = _POOL
    futs = [pool.submit(kernel, np.int64(b[k]), np.int64(b[k + 1]), *args) for k in range(1, n)]
    try:
        kernel(np.int64(b[0]), np.int64(b[1]), *args)
    finally:
        for fu in futs:
            fu.result()


SLICE_SKEW_BYTES = 192  # direction a's slice starts a x 3 cache lines later modulo 4 KiB (see below)


def _population_array(Q: int, shape, dtype) -> tuple[np.ndarray, np.ndarray]:
    """The state: a (Q, nx, ny, nz) view of one buffer whose direction slices are C-contiguous but
    ``SLICE_SKEW_BYTES`` apart modulo 4 KiB, 64-byte aligned; returns (buffer, view).

    With the slices back to back, a lattice whose slice size is a multiple of 4 KiB (200^3 float64:
    64 000 000 B) starts all Q slices at the same offset in a page, so the Q streams of a cell row
    fall in one L1 set (64 sets of 12 ways here) and evict each other, and every store 4K-aliases
    the loads of the other slices: the even AA step at 200^3 float64 ran at 70 MLUPS against 119 for
    the odd one (measured). Skewing each slice by 3 lines puts the 19 streams in 19 different sets.
    The padding is < 4 KiB per direction."""
    item = np.dtype(dtype).itemsize
    ncell = int(np.prod(shape))
    stride = ncell * item
    stride += (SLICE_SKEW_BYTES - stride) % 4096
    buf = np.empty(Q * stride // item + 64 // item, dtype=dtype)
    off = (-buf.ctypes.data % 64) // item
    nx, ny, nz = shape
    f = np.lib.stride_tricks.as_strided(buf[off:], shape=(Q, nx, ny, nz),
                                        strides=(stride, ny * nz * item, nz * item, item), writeable=True)
    return buf, f


class Fluid:
    """Lattice Boltzmann fluid on a box of ``shape`` = (nx, ny, nz) cells.

    Parameters: ``stencil`` "D3Q19" | "D3Q15"; ``collision`` "BGK" (MISSION eqs. 5, 7) | "TRT";
    ``tau`` relaxation time (viscosity nu = (tau - 1/2)/3); ``magic`` TRT parameter Lambda;
    ``precision`` "float32" | "float64"; ``faces`` dict (faces.py, default all periodic);
    ``body_force`` uniform force density (Guo forcing); ``weighting`` PSM weighting "paper" |
    "noble_torczynski" (psm.py).

    State: one population array (Q, nx, ny, nz) updated in place; ``state_bytes`` is its size.
    """

    def __init__(self, shape, stencil="D3Q19", collision="BGK", tau=0.8, magic=3.0 / 16.0,
                 precision="float32", faces=None, body_force=(0.0, 0.0, 0.0), weighting="paper"):
        shape = tuple(int(n) for n in shape)
        if len(shape) != 3 or min(shape) < 1:
            raise ValueError(f"shape={shape}: need three positive cell counts (nx, ny, nz)")
        if collision not in COLLISIONS:
            raise ValueError(f"collision={collision!r} unknown; use one of {COLLISIONS}")
        if precision not in PRECISIONS:
            raise ValueError(f"precision={precision!r} unknown; use one of {sorted(PRECISIONS)}")
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting={weighting!r} unknown; use one of {WEIGHTINGS}")
        if not (0.5 < tau < 10.0):
            raise ValueError(f"tau={tau}: must lie in (0.5, 10) for a stable, positive viscosity")
        if collision == "TRT" and not magic > 0:
            raise ValueError(f"magic={magic}: the TRT magic parameter must be > 0 (3/16 is usual)")
        F = np.asarray(body_force, dtype=np.float64).reshape(-1)
        if F.shape != (3,) or not np.all(np.isfinite(F)) or np.max(np.abs(F)) > 0.01:
            raise ValueError(f"body_force={body_force}: need 3 finite numbers with |F| <= 0.01 (lattice)")
        self.shape = shape
        self.vs = velocity_set(stencil)
        self.stencil = stencil
        self.collision = collision
        self.tau = float(tau)
        self.magic = float(magic)
        self.precision = precision
        self.dtype = PRECISIONS[precision]
        self.weighting = weighting
        self.body_force = F
        self.face_kind, self.face_value = parse_faces(faces)
        self.faces = faces
        wm = 1.0 / tau if collision == "BGK" else omega_minus(tau, magic)
        # the general path (kernels.py: the face rules, the PSM blend of their cells) and the moments
        # compute in float64 whatever the population dtype: their helpers compile once, not once per
        # precision (kernels.py docstring); the bulk kernels (codegen, self._bulk_prm) stay in it
        self._prm = kernels.make_prm(tau, wm, F)
        self._ci = np.ascontiguousarray(self.vs.c, dtype=np.int64)
        self._c = np.ascontiguousarray(self.vs.c, dtype=np.float64)
        self._w = self.vs.w.astype(np.float64)
        self._opp = self.vs.opp.copy()
        self._any_reflect = bool(np.any(self.face_kind != PERIODIC))
        # resting walls on the odd step: the periodic bulk kernels around a swap of slot pairs
        # (wall_swaps.py); the driver treats the swapped faces as periodic on that step
        self._swap_faces = wall_swaps.swap_faces(self.face_kind, self.face_value, shape)
        self._swaps = wall_swaps.swap_runs(
            wall_swaps.swap_pairs(shape, self._ci, self._opp, self._swap_faces, self.face_kind))
        self._buf, self._f = _population_array(self.vs.Q, shape, self.dtype)
        self._g = tuple(self._f[a] for a in range(self.vs.Q))  # disjoint slices for the row kernels
        self._gen = importlib.import_module(f"solver.lbm._generated.aa_{stencil.lower()}")
        self._bulk_prm = codegen.make_prm(self.vs, 1.0 / tau, wm, F, self.dtype)
        # the odd AA step runs the bulk kernels on mirrored populations (codegen module docstring),
        # with the body force negated
        self._bulk_prm_odd = codegen.make_prm(self.vs, 1.0 / tau, wm, -F, self.dtype, mirror=True)
        self._forced = bool(np.any(F != 0.0))
        self._parity = 0
        self.time = 0
        self._no_index = np.full((1, 1, 1), -1, dtype=np.int32)
        # the kernels' slot arguments without solid (never read): a field's types exactly (the plane
        # arrays of B and of the solid bits, u_s and the exchange in the population dtype), so that a
        # lattice with and without solid runs one compiled aa_step (another dtype here compiled it
        # twice per float32 stencil, ~4.5 s cold each, measured)
        self._no_slots = (np.zeros(shape[0] + 1, np.int64), np.zeros(0, np.int64),
                          np.zeros((1, 1), self.dtype), np.zeros((1, 1), np.uint64),
                          np.zeros((0, 3), self.dtype), np.zeros((0, 3), self.dtype))
        # likewise the rigid-body arguments without bodies (psm.PSMField.attach_bodies' types)
        i8, z3 = np.zeros(0, np.int64), np.zeros((0, 3))
        self._no_bodies = (False, z3, z3, z3, np.zeros(shape[0] + 1, np.int64), i8, i8,
                           np.zeros((0, 2), np.int64), np.zeros((0, 3), np.int32),
                           np.zeros((0, kernels.LANES)), np.zeros((0, 6)))
        self.set_equilibrium(1.0, (0.0, 0.0, 0.0))

    def set_face_density(self, face: str, rho: float) -> None:
        """Change the density a pressure face holds (``face`` in ``x-, x+, y-, y+, z-, z+``), from the
        next step on: a pressure ramp (solver/coupling/run.py) sets it every step."""
        if face not in FACE_NAMES:
            raise ValueError(f"face={face!r} unknown; use one of {FACE_NAMES}")
        k = FACE_NAMES.index(face)
        if self.face_kind[k] != PRESSURE:
            raise ValueError(f"face {face!r} is not a pressure face; only a pressure face holds a density")
        rho = float(rho)
        if not (0.5 < rho < 1.5):
            raise ValueError(f"face {face!r} density rho={rho} outside (0.5, 1.5); lattice densities must "
                             "stay near rho0 = 1 (|rho - 1| of a few percent)")
        self.face_value[k, 0] = rho

    # -- state -----------------------------------------------------------------------------------
    @property
    def viscosity(self) -> float:
        """Kinematic viscosity nu = c_s^2 (tau - 1/2) (lattice units)."""
        return (self.tau - 0.5) / 3.0

    @property
    def state_bytes(self) -> int:
        return int(self._buf.nbytes)

    def set_equilibrium(self, rho, u) -> None:
        """Set f = f^eq(rho, u) (MISSION eq. 6); rho scalar or (nx,ny,nz), u (3,) or (3,nx,ny,nz)."""
        rho = np.asarray(rho, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        if rho.ndim == 0 and u.shape == (3,):  # uniform: one cell's f^eq, filled per direction
            feq = equilibrium(rho.reshape(1), u.reshape(3, 1), self.vs)[:, 0]
            for a in range(self.vs.Q):
                self._f[a] = feq[a]
            self._parity = 0
            return
        rho = np.broadcast_to(rho, self.shape)
        if u.shape == (3,):
            u = u.reshape(3, 1, 1, 1)
        u = np.broadcast_to(u, (3,) + self.shape)
        for x in range(self.shape[0]):  # one x-plane at a time: no (Q, nx, ny, nz) float64 temporary
            self._f[:, x] = equilibrium(rho[x], u[:, x], self.vs)
        self._parity = 0

    def populations(self) -> np.ndarray:
        """Natural-layout pre-collision populations (Q, nx, ny, nz), whatever the AA parity (a copy)."""
        out = np.empty_like(self._f)
        run_slabs(kernels.aa_populations, self.shape[0], self._threads(), self._f, self._parity, self._ci,
                  self._opp, self.face_kind, out)
        return out

    def load_populations(self, f) -> None:
        """Replace the state by natural-layout populations f (Q, nx, ny, nz)."""
        f = np.asarray(f)
        if f.shape != self._f.shape:
            raise ValueError(f"populations shape {f.shape} != expected {self._f.shape}")
        if not np.all(np.isfinite(f)):
            raise ValueError("populations contain NaN or inf")
        self._f[...] = f
        self._parity = 0

    def aa_state(self) -> tuple[np.ndarray, int]:
        """The raw in-place AA storage (a copy) and its parity: with :meth:`load_aa_state` a checkpoint
        that resumes with exactly the step sequence of an uninterrupted run (the two parities agree
        only to round-off, see codegen's module docstring)."""
        return self._f.copy(), int(self._parity)

    def load_aa_state(self, f, parity: int) -> None:
        """Restore a state saved by :meth:`aa_state`."""
        f = np.asarray(f)
        if f.shape != self._f.shape or f.dtype != self._f.dtype:
            raise ValueError(f"AA state {f.shape} {f.dtype} != expected {self._f.shape} {self._f.dtype}")
        if parity not in (0, 1):
            raise ValueError(f"AA parity {parity!r} must be 0 or 1")
        if not np.all(np.isfinite(f)):
            raise ValueError("populations contain NaN or inf")
        self._f[...] = f
        self._parity = int(parity)

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        """(rho (nx,ny,nz), u (3,nx,ny,nz)) with u = (sum f c + F/2)/rho (MISSION eqs. 9, 10)."""
        rho = np.empty(self.shape, dtype=self.dtype)
        u = np.empty((3,) + self.shape, dtype=self.dtype)
        run_slabs(kernels.aa_moments, self.shape[0], self._threads(), self._f, self._parity, self._ci,
                  self._c, self._opp, self.face_kind, self._prm, rho, u)
        return rho, u

    def check_state(self, solid=None) -> dict:
        """The stability figures of the current state in one pass over the populations, no field
        stored (``kernels.aa_check``): ``umax`` (largest |u|, lattice units) and ``umax_cell``;
        ``drho`` (largest |rho - 1| over the cells holding fluid: with ``solid = (index, phi)``, the
        PSM slots of :meth:`step`, cells at phi = 1 are left out); ``bad_rho_cell`` / ``bad_u_cell``,
        the first cell (C order) whose density / velocity is NaN or Inf, or None. Same figures as
        from :meth:`moments`, without the (4, nx, ny, nz) arrays and the float64 passes over them
        (220 -> ~10 ms at 120 x 120 x 142)."""
        nx = self.shape[0]
        out = np.full((nx, 5), np.nan)
        has_solid = solid is not None
        index, phi = solid[:2] if has_solid else (_NO_INDEX, _NO_PHI)
        run_slabs(kernels.aa_check, nx, self._threads(), self._f, self._parity, self._ci, self._c, self._opp,
                  self.face_kind, self._prm, has_solid, index, phi, out)
        rows = out[~np.isnan(out[:, 0])]
        best = max(range(len(rows)), key=lambda k: (rows[k, 0], -rows[k, 1]))

        def first(col):
            v = rows[:, col][rows[:, col] >= 0]
            return None if v.size == 0 else tuple(int(i) for i in np.unravel_index(int(v.min()), self.shape))

        umax2, imax = rows[best, 0], int(rows[best, 1])
        return {"umax": float(np.sqrt(umax2)) if umax2 >= 0 else float("nan"),
                "umax_cell": tuple(int(i) for i in np.unravel_index(imax, self.shape)) if imax >= 0 else None,
                "drho": float(rows[:, 2].max()), "bad_rho_cell": first(3), "bad_u_cell": first(4)}

    def density(self) -> np.ndarray:
        return self.moments()[0]

    def velocity(self) -> np.ndarray:
        return self.moments()[1]

    def slice_means(self, axis: int = 2, weights=None) -> tuple[np.ndarray, np.ndarray]:
        """Means over planes normal to ``axis`` of rho and u, weighted (e.g. by 1 - phi) if given."""
        rho, u = self.moments()
        other = tuple(d for d in range(3) if d != axis)
        if weights is None:
            return rho.mean(axis=other, dtype=np.float64), u.mean(axis=tuple(d + 1 for d in other),
                                                                 dtype=np.float64)
        wgt = np.broadcast_to(np.asarray(weights, dtype=np.float64), self.shape)
        norm = wgt.sum(axis=other)
        return ((rho * wgt).sum(axis=other) / norm,
                (u * wgt).sum(axis=tuple(d + 1 for d in other)) / norm)

    # -- time stepping ---------------------------------------------------------------------------
    def _threads(self) -> int:
        """Threads of the lattice kernels: Numba's count, 1 below ``SERIAL_BELOW_CELLS`` cells."""
        return 1 if self._f[0].size < SERIAL_BELOW_CELLS else numba.get_num_threads()

    def psm_field(self, index=None) -> PSMField:
        """A PSM field (psm.PSMField) for this lattice's shape, dtype and weighting, without slots;
        ``index`` (int32, the lattice's shape) is shared if given (a mapper's, rewritten in place)."""
        return PSMField(self.shape, self.dtype, self.weighting == "noble_torczynski", self.tau, index)

    def field_of(self, solid) -> tuple[PSMField, np.ndarray]:
        """A solid list (psm.Solid) as a field of its own, its slots in x-plane order
        (psm.plane_order); (field, the list's slot of each field slot)."""
        offs, cells, slots = plane_order(solid.index)
        fd = self.psm_field(index=solid.index)
        fd.attach_slots(offs, cells, solid.phi[slots], solid.velocity[slots].astype(self.dtype),
                        np.zeros((cells.size, 3), self.dtype))
        return fd, slots

    def step(self, n: int = 1, solid=None, check: bool = True) -> None:
        """Advance n steps. ``solid``: a :class:`psm.PSMField` (its ``exchange`` is that of the last
        step; with rigid bodies attached, its ``part6`` the entries' loads instead), or a psm.Solid or
        (index, phi, u_s[, exchange]), whose exchange (M, 3) is filled with the momentum given by the
        fluid to the solid, summed over the n steps (solid held fixed).
        ``check=False`` skips the per-cell validation of a solid list (one pass over the lattice) for
        a list valid by construction."""
        field, slots = None, None
        if isinstance(solid, PSMField):
            field = solid
            if field.shape != self.shape or field.dtype != self.dtype:
                raise ValueError(f"PSM field {field.shape} {field.dtype} != lattice {self.shape} "
                                 f"{np.dtype(self.dtype)}; make it with Fluid.psm_field")
        else:
            solid = as_solid(solid)
            if solid is not None:
                if check:
                    solid.validate(self.shape)
                elif solid.exchange.shape != (solid.phi.shape[0], 3):
                    raise ValueError(f"solid exchange shape {solid.exchange.shape} != "
                                     f"({solid.phi.shape[0]}, 3)")
                solid.exchange[...] = 0.0  # slots no cell refers to keep a zero exchange
                field, slots = self.field_of(solid)
        bodies = self._no_bodies
        if field is None:
            args = (False, self._no_index, *self._no_slots)
        else:
            args = (True, field.index, field.plane_offs, field.slot_cell, field.plane_weight,
                    field.plane_bits, field.u_s, field.exchange)
            if field.bodies is not None:
                bodies = (True, *field.bodies)
        threads = self._threads()
        nt = self.weighting == "noble_torczynski"
        ntf = self.dtype(1.0 if nt else 0.0)
        swaps = self._swaps.shape[0] > 0
        for _ in range(int(n)):
            odd_swaps = swaps and self._parity == 1
            if odd_swaps:
                wall_swaps.swap_slots(self._f, self._swaps)
            run_slabs(self._gen.aa_step, self.shape[0], threads, self._f, *self._g, self._parity,
                      self._bulk_prm, self._bulk_prm_odd, self._forced, self._ci, self._c, self._w,
                      self._opp, self._prm, self.face_kind, self.face_value, self._swap_faces, *args, nt,
                      ntf, *bodies)
            if odd_swaps:
                wall_swaps.swap_slots(self._f, self._swaps)
            if slots is not None:  # a solid list: its exchange summed over the steps, in float64
                solid.exchange[slots] += field.exchange
            self._parity ^= 1
            self.time += 1
