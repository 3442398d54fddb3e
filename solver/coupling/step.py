"""The coupled LBM-PSM-DEM step (MISSION eqs. 5-12 joined to eqs. 1-4).

Order of operations of one LBM step ``n -> n + 1`` (lattice time step ``dt``):

1. **map** phi from the particle positions at ``t_n`` (:mod:`solver.coupling.solid_fraction`, the
   (particle, cell) pairs and their shares; done at the end of the previous step, or at start-up);
   the mapper's own u_s sums are skipped (it maps spheres at rest), u_s is formed in step 2;
2. **collide-stream with PSM**: one LBM step on the solid list as a ``solver.lbm.psm.PSMField``
   (its slots in x-plane order, B per slot from phi) with the particles attached as rigid bodies
   (``PSMField.attach_bodies``): each plane reads B from the field's plane arrays (made per map),
   forms u_s in buffers in cache from the particles' velocities and spins on the map's (particle,
   cell) pairs, collides, and sums each (particle, plane) entry's force and torque from the momentum
   exchange E (fluid -> solid) still in cache -- the u_s refresh and the first pass of the force sum
   fused into the step (u_s the sums of ``SolidMapper.update_velocity`` in its order, bit for bit;
   the loads those of ``forces.hydrodynamic_loads`` summed per vector lane, equal to round-off;
   tests/coupling/test_dense_field.py);
3. **sum forces**: F_p, T_p from the entries' loads (:func:`solver.coupling.forces.entry_loads`), in
   SI; with
   ``force_averaging`` the loads applied are the mean of this step's and the previous step's,
   ``(F^n + F^{n-1}) / 2`` (damps the noise of particles crossing grid lines; Ladd 1994,
   Strack & Cook 2007), the first step uses ``F^0``;
4. **DEM substeps**: ``dem_substeps`` DEM steps of ``dt / dem_substeps`` (from :mod:`solver.units`)
   with the hydrodynamic loads held constant; contacts and buoyancy-reduced gravity act in the DEM;
5. **update phi** from the new particle state (step 1 of the next step). With
   ``numerics.remap_displacement_cells`` = delta > 0 (a "skin", like a Verlet list's), phi is re-mapped
   only once some particle has moved more than delta cells (max-norm) since the last map; until then
   only the particles' velocities and spins are taken for the next step's u_s on the standing map
   (for a rigid sphere the cells and shares depend on its position alone). phi then lags the
   particles by at most delta: the solid surface is misplaced by <= delta cells (0.05 cells = 0.8% of
   d at 6 cells/d; the measured effect on a settling sphere is 2e-4, tests/coupling/test_run.py).
   delta = 0 (the default) maps every step.

The particles are therefore one LBM step behind the fluid in the force they feel (explicit,
first-order coupling in time), and the DEM resolves contacts on its own, finer clock. What the
subcycling costs in accuracy: the hydrodynamic load on a particle is frozen during the
``dem_substeps`` substeps, so a collision shorter than ``dt`` sees no fluid lubrication change
within it (the fluid time step bounds how fast the drag can respond, which matters only for
Stokes numbers of order one and below).

Particles whose state no DEM can evolve (all fixed, or none) are moved kinematically by
:class:`KinematicParticles` with the same interface.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from solver.coupling.forces import entry_loads
from solver.coupling.solid_fraction import SolidList, SolidMapper
from solver.units import Units

__all__ = ["CoupledStep", "KinematicParticles"]


class KinematicParticles:
    """Particles that move with their given velocity and spin only (all fixed, or no particles).

    Same interface as :class:`solver.dem.system.DEM` where the coupling uses it.
    """

    def __init__(
        self, position, velocity, angular_velocity, radius, density, dt: float, box_lo, box_hi, periodic
    ):
        self.position = np.array(position, dtype=np.float64).reshape(-1, 3)
        n = self.position.shape[0]
        self.velocity = np.array(velocity, dtype=np.float64).reshape(n, 3)
        self.angular_velocity = np.array(angular_velocity, dtype=np.float64).reshape(n, 3)
        self.radius = np.array(radius, dtype=np.float64).reshape(n)
        self.density = np.array(density, dtype=np.float64).reshape(n)
        self.fixed = np.ones(n, dtype=bool)
        self.dt = float(dt)
        self.lo = np.asarray(box_lo, dtype=np.float64)
        self.hi = np.asarray(box_hi, dtype=np.float64)
        self.periodic = np.asarray(periodic, dtype=bool)
        self.n = n
        self.time = 0.0
        self.steps_done = 0

    def step(self, n: int = 1, external_force=None, external_torque=None) -> None:
        n = int(n)
        if n and np.any(self.velocity):
            self.position += n * self.dt * self.velocity
            length = self.hi - self.lo
            per = self.periodic
            self.position[:, per] = self.lo[per] + np.mod(self.position[:, per] - self.lo[per], length[per])
        self.time += n * self.dt
        self.steps_done += n

    def contacts(self) -> dict[str, np.ndarray]:
        z = np.zeros((0, 3))
        return {
            "i": np.zeros(0, np.int64),
            "j": np.zeros(0, np.int64),
            "point": z,
            "force": z,
            "overlap": np.zeros(0),
        }

    def state_dict(self) -> dict[str, Any]:
        return {"position": self.position.copy(), "time": self.time, "steps_done": self.steps_done}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.position[...] = state["position"]
        self.time = float(state["time"])
        self.steps_done = int(state["steps_done"])


class CoupledStep:
    """One coupled step of a fluid (``solver.lbm.fluid.Fluid``) and particles (DEM or kinematic).

    ``units`` converts between the DEM's SI state and the lattice; ``mapper`` maps spheres to the
    solid list; ``dem_substeps`` DEM steps per LBM step; ``force_averaging`` averages the loads over
    two LBM steps. After :meth:`step`, ``force``/``torque`` (N, 3) [N, N m] hold the loads applied
    during it and ``solid`` the solid list of the new particle state.
    """

    def __init__(
        self,
        fluid,
        particles,
        units: Units,
        mapper: SolidMapper,
        dem_substeps: int = 1,
        force_averaging: bool = False,
        remap_displacement: float = 0.0,
    ):
        self.fluid = fluid
        self.particles = particles
        self.units = units
        self.mapper = mapper
        self.dem_substeps = int(dem_substeps)
        if self.dem_substeps < 1:
            raise ValueError(f"dem_substeps={dem_substeps}: need at least 1 DEM step per LBM step")
        self.force_averaging = bool(force_averaging)
        self.remap_displacement = float(remap_displacement)
        if not 0.0 <= self.remap_displacement <= 0.1:
            raise ValueError(f"remap_displacement={remap_displacement} cells: must lie in [0, 0.1]")
        if mapper.us_dtype != np.dtype(fluid.dtype):  # the LBM step reads u_s in place
            raise ValueError(f"the solid mapper stores u_s as {mapper.us_dtype} but the lattice is "
                             f"{np.dtype(fluid.dtype)}: make it with SolidMapper(..., us_dtype=fluid.dtype)")
        self.remaps = 0  # full phi maps done (the start-up one included)
        n = particles.position.shape[0]
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self._prev = None  # (F, T) of the previous step, for force averaging
        self._exchange = np.empty((0, 3), fluid.dtype)  # the slots' exchange, in the population dtype
        # the particles' rigid motion (lattice units) that each LBM step forms u_s from, and the
        # per-entry loads it fills (psm.PSMField.attach_bodies), kept between maps
        self._v = np.zeros((n, 3))
        self._w = np.zeros((n, 3))
        self._part6 = np.empty((0, 6))
        # the solid list in the form the LBM kernels read (slots by x-plane); its index is the mapper's
        self.field = fluid.psm_field(index=mapper.index)
        self.steps = 0
        # kinematic particles at rest never move: their solid list is mapped once
        self._static = isinstance(particles, KinematicParticles) and not (
            np.any(particles.velocity) or np.any(particles.angular_velocity)
        )
        self.solid: SolidList = self.map()
        self.timings = {"lbm": 0.0, "map": 0.0, "forces": 0.0, "dem": 0.0}
        self.timed = False

    def map(self, x_lattice=None) -> SolidList:
        """Solid list of the current particle state (positions/velocities converted to lattice); phi at
        ``x_lattice`` instead of the current positions if given (a resumed run's last map)."""
        u, p = self.units, self.particles
        x = u.to_lattice(p.position, "length") if x_lattice is None else np.asarray(x_lattice, float)
        v = u.to_lattice(p.velocity, "velocity")
        w = u.to_lattice(p.angular_velocity, "angular_velocity")
        # phi only (no v, w: the mapper's own u_s is not read, so its velocity sums are skipped)
        s = self.mapper.map(x, u.to_lattice(p.radius, "length"))
        self.remaps += 1
        # the LBM's field: the list's slots (x-plane order), B from phi; u_s at every step from the
        # particles' rigid motion on this map (one formula whether or not phi was re-mapped), the
        # loads summed per entry within the step
        self.field.attach_slots(s.plane_offs, s.slot_cell, s.phi, s.u_s, self._exchange_buffer(s.n_slots))
        ne = s.ent_p.shape[0]
        if self._part6.shape[0] < ne:
            self._part6 = np.empty((max(int(1.5 * ne), 1024), 6))
        self._set_motion(s, v, w)
        self.field.attach_bodies(s.x, self._v, self._w, s.ptr, s.ent_p, s.ent_ii, s.ent_off, s.ent_n,
                                 s.pair_slot, s.pair_w, s.pair_j, s.pair_k, self._part6[:ne], runs=s.runs)
        return s

    def _set_motion(self, s: SolidList, v, w) -> None:
        """The particle velocities and spins (lattice units) the next LBM step forms u_s from, checked
        as a u_s refresh checks them (SolidMapper.check_motion)."""
        v, w = self.mapper.check_motion(s, v, w)
        self._v[...] = v
        self._w[...] = w

    def _refresh(self) -> None:
        """Step 5: re-map phi if a particle has moved more than ``remap_displacement`` cells since the
        last map (always when it is 0), else refresh only u_s on the standing map."""
        if self.remap_displacement > 0.0:
            x = self.units.to_lattice(self.particles.position, "length")
            moved = float(np.max(np.abs(x - self.solid.x))) if x.size else 0.0
            if moved <= self.remap_displacement:
                u, p = self.units, self.particles
                self._set_motion(self.solid, u.to_lattice(p.velocity, "velocity"),
                                 u.to_lattice(p.angular_velocity, "angular_velocity"))
                return
        self.solid = self.map()

    def _exchange_buffer(self, m: int) -> np.ndarray:
        """The slots' exchange (m, 3): a view of a buffer kept between maps, grown by 1.5x when the
        slots outgrow it (every step writes each slot)."""
        if self._exchange.shape[0] < m:
            self._exchange = np.empty((max(int(1.5 * m), 1024), 3), self.fluid.dtype)
        return self._exchange[:m]

    def step(self) -> None:
        """Advance one LBM step and ``dem_substeps`` DEM steps (module docstring, steps 2-5)."""
        import time

        clock = time.perf_counter if self.timed else None
        t0 = clock() if clock else 0.0
        s = self.solid
        self.fluid.step(1, solid=self.field)  # u_s from self._v, self._w; fills the entries' loads
        t1 = clock() if clock else 0.0
        f_lat, t_lat = entry_loads(s, self.field.bodies[-1])
        f = self.units.to_physical(f_lat, "force")
        t = self.units.to_physical(t_lat, "torque")
        if self.force_averaging:
            prev = self._prev if self._prev is not None else (f, t)
            self._prev = (f, t)
            f, t = 0.5 * (f + prev[0]), 0.5 * (t + prev[1])
        self.force, self.torque = f, t
        t2 = clock() if clock else 0.0
        self.particles.step(self.dem_substeps, external_force=f, external_torque=t)
        t3 = clock() if clock else 0.0
        if not self._static:
            self._refresh()
        self.steps += 1
        if clock:
            t4 = clock()
            self.timings["lbm"] += t1 - t0
            self.timings["forces"] += t2 - t1
            self.timings["dem"] += t3 - t2
            self.timings["map"] += t4 - t3

    # -- checkpoint ------------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "force": self.force.copy(),
            "torque": self.torque.copy(),
            "prev": None if self._prev is None else (self._prev[0].copy(), self._prev[1].copy()),
            "x_map": self.solid.x.copy(),  # where phi was last mapped (lattice units)
        }

    def load_state(self, state: dict[str, Any]) -> None:
        self.steps = int(state["steps"])
        self.force, self.torque = state["force"].copy(), state["torque"].copy()
        self._prev = state["prev"]
        x_map = state.get("x_map") if self.remap_displacement > 0.0 else None
        self.solid = self.map(x_map)
