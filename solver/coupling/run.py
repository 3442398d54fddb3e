"""``run_scene``: build the fluid and the particles of a scene, run the coupled steps, write the run file.

The run file follows docs/architecture.md ("Run file"). Outputs are taken at ``t = 0`` and every
``output_every_steps`` steps. A checkpoint (the LBM's raw AA storage and its parity, DEM state with
contact history, the coupling's loads, the step counter and the outputs so far) is written atomically every
``checkpoint_interval_s`` wall seconds when a checkpoint path is given, and a run finding a
checkpoint of the same scene (config hash) resumes from it: the result is bitwise the one of an
uninterrupted run for the same thread count. The checkpoint is removed when the run completes.

Stability: every ``check_every`` steps (and at every output) the run stops with :class:`RunError`
naming the cause, the time and the place if the fluid holds NaN/Inf, the largest lattice velocity
exceeds ``MACH_STOP_FACTOR`` times the scene's ``max_lattice_velocity`` (a warning is logged once
above 1 times), a particle state is not finite or moves faster than that lattice speed, or two
particles (or a particle and a wall) overlap by more than ``MAX_OVERLAP_FRACTION`` of the smaller
diameter. The run file is then written with the outputs up to the last good one (never NaN).
"""

from __future__ import annotations

import json
import math
import os
import pickle
import sys
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from solver.config import ConfigError, Scene
from solver.coupling.solid_fraction import SolidMapper
from solver.coupling.step import CoupledStep, KinematicParticles
from solver.io.netcdf import config_hash, write_netcdf_atomic
from solver.units import CS2, DerivedNumerics, Units, derive_numerics

__all__ = ["RunError", "run_scene", "build", "MACH_STOP_FACTOR", "MAX_OVERLAP_FRACTION"]

MACH_STOP_FACTOR = 2.0
MAX_OVERLAP_FRACTION = 0.1
CHECK_EVERY = 10
CHECKPOINT_INTERVAL_S = 600.0
FACE_KEYS = {"x_min": "x-", "x_max": "x+", "y_min": "y-", "y_max": "y+", "z_min": "z-", "z_max": "z+"}


class RunError(RuntimeError):
    """A run that went wrong (unstable, corrupt state): ``cause``, simulated ``time_s``, ``where``."""

    def __init__(self, cause: str, time_s: float, where: str, hint: str = ""):
        self.cause, self.time_s, self.where, self.hint = cause, time_s, where, hint
        msg = f"run stopped at t = {time_s:.6g} s: {cause} ({where})"
        if hint:
            msg += f"; {hint}"
        super().__init__(msg)


# ------------------------------------------------------------------------------------------ particles
def _pack_cached(scene: Scene, out_path: Path, threads: int | None) -> Path:
    """Pack ``particles.pack`` once; the packing is cached beside the output, keyed by its config."""
    cfg = scene.particles.pack
    key = config_hash(cfg.model_dump(mode="json"))[:12]
    path = out_path.parent / f"{out_path.stem}.packing-{key}.nc"
    if not path.exists():
        try:
            from solver.packing import pack_from_config
        except ImportError as exc:
            raise ConfigError(
                [
                    f"particles.pack: the packer solver.dem.pack is not available ({exc}); "
                    "give particles.packing_file from `python -m solver pack` instead"
                ]
            ) from None
        print(f"run: packing {cfg.n_particles} particles into {path}", file=sys.stderr)
        pack_from_config(cfg, path, threads=threads)
    return path


def load_particles(scene: Scene, out_path: Path, threads: int | None = None) -> dict[str, np.ndarray]:
    """Particle arrays (SI) of the scene: position, velocity, angular_velocity, radius, density, fixed."""
    p = scene.particles
    if p.spheres is not None:
        s = p.spheres
        return {
            "position": np.array([q.centre_m for q in s], dtype=float).reshape(-1, 3),
            "velocity": np.array([q.velocity_m_s for q in s], dtype=float).reshape(-1, 3),
            "angular_velocity": np.array([q.angular_velocity_rad_s for q in s], dtype=float).reshape(-1, 3),
            "radius": np.array([q.diameter_m / 2 for q in s], dtype=float),
            "density": np.array([q.density_kg_m3 for q in s], dtype=float),
            "fixed": np.array([q.fixed for q in s], dtype=bool),
        }
    path = Path(p.packing_file) if p.packing_file is not None else _pack_cached(scene, out_path, threads)
    with xr.open_dataset(path) as ds:
        # packing positions are in the packing box frame starting at 0: place the bed on the
        # particle box floor (docs/architecture.md, "DEM box vs fluid domain")
        pos = ds["position"].values.astype(float) + np.asarray(scene.domain.particle_box()[0])
        radius = ds["radius"].values.astype(float)
        density = ds["particle_density"].values.astype(float)
    n = len(radius)
    return {
        "position": pos,
        "velocity": np.zeros((n, 3)),
        "angular_velocity": np.zeros((n, 3)),
        "radius": radius,
        "density": density,
        "fixed": np.zeros(n, dtype=bool),
    }


def _check_inside(scene: Scene, parts: dict[str, np.ndarray]) -> None:
    """Every sphere inside the DEM (particle) box on its non-periodic axes, up to the wall overlap of a
    loaded contact."""
    size = np.asarray(scene.domain.size_m)
    blo, bhi = (np.asarray(b, dtype=float) for b in scene.domain.particle_box())
    periodic = np.asarray(scene.domain.faces.periodic())
    x, r = parts["position"], parts["radius"]
    if not len(r):
        return
    x[:, periodic] = np.mod(x[:, periodic], size[periodic])
    errors = []
    for a in range(3):
        if periodic[a]:
            continue
        # a settled bed presses on its floor: a loaded wall contact overlaps the wall (the paper's
        # 3000-grain bed: 1.1% of r under 12 layers), so allow what the run itself allows, an overlap
        # of MAX_OVERLAP_FRACTION of the diameter; beyond that the sphere is misplaced
        tol = MAX_OVERLAP_FRACTION * 2.0 * r
        lo = np.nonzero(x[:, a] - r < blo[a] - tol)[0]
        hi = np.nonzero(x[:, a] + r > bhi[a] + tol)[0]
        for idx, side in ((lo, f"below {blo[a]:g} m"), (hi, f"above {bhi[a]:g} m")):
            if len(idx):
                errors.append(
                    f"particles: {len(idx)} sphere(s) reach {side} on axis {'xyz'[a]} (first: #{idx[0]}"
                    f" at {x[idx[0]].tolist()} m, radius {r[idx[0]]:g} m); enlarge domain.size_m / "
                    "the particle box or move the spheres inside it"
                )
    if errors:
        raise ConfigError(errors)


def check_placement(scene: Scene) -> int | None:
    """``python -m solver check``'s placement test: the scene's given spheres (inline or a packing file)
    inside the particle box, as ``run`` refuses them (:func:`_check_inside`); the number of spheres
    checked, or None for a ``pack:`` the run packs first (placed by the packer)."""
    p = scene.particles
    if p.spheres is None and p.packing_file is None:
        return None
    parts = load_particles(scene, Path("."))
    _check_inside(scene, parts)
    return len(parts["radius"])


def build_particles(scene: Scene, num: DerivedNumerics, parts: dict[str, np.ndarray]):
    """A DEM (any free particle) or :class:`KinematicParticles` (all fixed, or none)."""
    size = np.asarray(scene.domain.size_m, dtype=float)
    periodic = np.asarray(scene.domain.faces.periodic())
    dt = num.dem_dt_s if num.dem_dt_s is not None else (num.dt_s or 1.0)
    if len(parts["radius"]) == 0 or parts["fixed"].all():
        return KinematicParticles(
            parts["position"],
            parts["velocity"],
            parts["angular_velocity"],
            parts["radius"],
            parts["density"],
            dt,
            np.zeros(3),
            size,
            periodic,
        )
    from solver.dem.system import DEM, Box, Particles
    from solver.packing import dem_law

    try:
        particles = Particles(
            position=parts["position"],
            radius=parts["radius"],
            density=parts["density"],
            velocity=parts["velocity"],
            angular_velocity=parts["angular_velocity"],
            fixed=parts["fixed"],
        )
        blo, bhi = scene.domain.particle_box()
        box = Box(lo=np.asarray(blo, dtype=float), hi=np.asarray(bhi, dtype=float), periodic=periodic)
        return DEM(
            particles,
            box,
            dem_law(scene.contact.particle_particle),
            dem_law(scene.contact.particle_wall),
            gravity=scene.gravity_m_s2,
            fluid_density=scene.fluid.density_kg_m3,
            dt=dt,
            # the units module already refused a step above the limit; this guards round-off only
            min_steps_per_contact=num.limits["min_dem_steps_per_contact"] * (1 - 1e-6),
        )
    except ValueError as exc:
        raise ConfigError([f"particles/contact: the DEM refuses this scene: {exc}"]) from None


# ---------------------------------------------------------------------------------------------- fluid
def lbm_faces(scene: Scene, num: DerivedNumerics, units: Units) -> dict[str, tuple]:
    """Scene faces -> LBM faces (docs/architecture.md): wall velocity and pressure in lattice units."""
    out = {}
    for name, face in scene.domain.faces.items():
        key = FACE_KEYS[name]
        if face.kind == "periodic":
            out[key] = ("periodic",)
        elif face.kind == "wall":
            out[key] = ("wall", tuple(float(v) for v in units.to_lattice(face.velocity_m_s, "velocity")))
        else:
            out[key] = ("pressure", float(num.face_lattice_density[name]))
    return out


def _fluid(Fluid, scene: Scene, num: DerivedNumerics, units: Units):
    nm = scene.numerics
    return Fluid(
        num.grid_shape,
        stencil=nm.stencil,
        collision=nm.collision,
        tau=num.tau,
        magic=nm.trt_magic,
        precision=nm.precision,
        faces=lbm_faces(scene, num, units),
        body_force=num.lattice_body_force,
        weighting=nm.psm_weighting,
    )


def initial_density_profile(lo: float, hi: float, n: int, solid_span: tuple[float, float] | None):
    """Lattice density along the axis of two pressure faces at the start of a run.

    Without particles: linear between the faces. With a bed of particles spanning the cell-centre
    range ``solid_span`` (lattice units along that axis): the steady Darcy state — the whole drop
    across the bed, uniform density in the clear fluid below and above it. Starting there avoids the
    start-up overshoot of the bed's gradient that a linear profile gives (the clear fluid's excess
    pressure must otherwise first relax through acoustic waves, and the bed briefly sees more than
    the imposed gradient).
    """
    z = np.arange(n) + 0.5
    if solid_span is None or solid_span[1] - solid_span[0] < 1.0:
        return lo + (hi - lo) * z / n
    zb, zt = solid_span
    return lo + (hi - lo) * np.clip((z - zb) / (zt - zb), 0.0, 1.0)


def build_fluid(scene: Scene, num: DerivedNumerics, units: Units, parts: dict[str, np.ndarray] | None = None):
    from solver.lbm.fluid import Fluid

    try:
        fl = _fluid(Fluid, scene, num, units)
    except ValueError as exc:
        raise ConfigError([f"fluid/numerics: the LBM refuses this scene: {exc}"]) from None
    for a, ax in enumerate("xyz"):
        lo, hi = num.face_lattice_density.get(f"{ax}_min"), num.face_lattice_density.get(f"{ax}_max")
        if lo is not None and hi is not None:
            n = num.grid_shape[a]
            span = None
            if parts is not None and len(parts["radius"]):
                x, r = parts["position"][:, a], parts["radius"]
                span = (float(np.min(x - r)) / units.dx_m, float(np.max(x + r)) / units.dx_m)
            prof = initial_density_profile(lo, hi, n, span)
            shape = [1, 1, 1]
            shape[a] = n
            fl.set_equilibrium(np.broadcast_to(prof.reshape(shape), num.grid_shape), (0.0, 0.0, 0.0))
            break
    return fl


def build(scene: Scene, out_path: str | os.PathLike = "run.nc", threads: int | None = None):
    """(numerics, units, CoupledStep or None, particles) for a scene, ready to step."""
    num = derive_numerics(scene)
    parts = load_particles(scene, Path(out_path), threads)
    _check_inside(scene, parts)
    particles = build_particles(scene, num, parts)
    if not scene.solve_fluid:
        return num, None, None, particles
    units = num.units
    fluid = build_fluid(scene, num, units, parts)
    # hydrodynamic-radius offset (lattice cells, Ladd 1994), once the scene numerics carry it
    offset = float(getattr(scene.numerics, "hydrodynamic_radius_offset_cells", 0.0) or 0.0)
    mapper = SolidMapper(num.grid_shape, scene.domain.faces.periodic(), scene.numerics.solid_fraction,
                         radius_offset=offset, us_dtype=fluid.dtype, runs=True)
    coupled = CoupledStep(fluid, particles, units, mapper, num.dem_substeps, scene.numerics.force_averaging,
                          scene.numerics.remap_displacement_cells)
    return num, units, coupled, particles


# -------------------------------------------------------------------------------------------- outputs
@dataclass
class Outputs:
    time: list[float] = field(default_factory=list)
    position: list[np.ndarray] = field(default_factory=list)
    velocity: list[np.ndarray] = field(default_factory=list)
    angular_velocity: list[np.ndarray] = field(default_factory=list)
    force: list[np.ndarray] = field(default_factory=list)
    superficial: list[np.ndarray] = field(default_factory=list)
    pressure: list[np.ndarray] = field(default_factory=list)
    mean_u: list[np.ndarray] = field(default_factory=list)
    contacts: list[tuple[np.ndarray, ...]] = field(default_factory=list)
    # warnings the run printed, once per kind (kind -> (largest value, its message)); checkpointed with
    # the outputs, so a resumed run neither repeats them nor loses them; the file's run_warnings
    warnings: dict[str, tuple[float, str]] = field(default_factory=dict)


def fluid_slices(coupled: CoupledStep, units: Units) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per horizontal slice: superficial velocity (1/A) sum (1 - phi) u_z dx^2, mean excess pressure and
    mean fluid velocity weighted by 1 - phi (SI)."""
    rho, u = coupled.fluid.moments()
    rho = rho.astype(np.float64)
    u = u.astype(np.float64)
    wf = 1.0 - coupled.solid.dense_phi()
    norm = wf.sum(axis=(0, 1))
    area = wf.shape[0] * wf.shape[1]
    safe = np.where(norm > 0, norm, 1.0)
    mean_u = np.where(norm > 0, (u * wf).sum(axis=(1, 2)) / safe, 0.0).T  # (nz, 3)
    superficial = (u[2] * wf).sum(axis=(0, 1)) / area
    drho = np.where(norm > 0, ((rho - 1.0) * wf).sum(axis=(0, 1)) / safe, 0.0)
    return (
        units.to_physical(superficial, "velocity"),
        units.to_physical(drho * CS2, "pressure"),
        units.to_physical(mean_u, "velocity"),
    )


def imposed_pressure_drop(scene: Scene, times) -> np.ndarray | None:
    """Excess pressure of the first pressure face minus the second at ``times`` [Pa] (their ramps
    applied), or None unless the scene has exactly two pressure faces."""
    faces = [f for _, f in scene.domain.faces.items() if f.kind == "pressure"]
    if len(faces) != 2:
        return None
    rho_f = float(scene.fluid.density_kg_m3)
    g = float(np.linalg.norm(scene.gravity_m_s2))
    return np.array([faces[0].value_at(t, rho_f, g) - faces[1].value_at(t, rho_f, g) for t in times],
                    dtype=np.float64).reshape(-1)


def apply_face_ramps(fluid, ramps: dict[str, list[float]], step: int) -> None:
    """Set each ramped pressure face's lattice density for the step that starts at ``step``:
    ``ramps`` = DerivedNumerics.face_ramps (name -> [start step, end step, density at start, at end]),
    linear between start and end, held before and after. A function of the step number only, so a
    resumed run applies exactly what an uninterrupted one does."""
    for name, (s0, s1, r0, r1) in ramps.items():
        w = min(1.0, max(0.0, (step - s0) / (s1 - s0)))
        fluid.set_face_density(FACE_KEYS[name], r0 + w * (r1 - r0))


def record(out: Outputs, t: float, particles, coupled: CoupledStep | None, units: Units | None) -> None:
    out.time.append(t)
    out.position.append(particles.position.copy())
    out.velocity.append(particles.velocity.copy())
    out.angular_velocity.append(particles.angular_velocity.copy())
    out.force.append(coupled.force.copy() if coupled is not None else np.zeros_like(particles.position))
    if coupled is not None:
        s, p, m = fluid_slices(coupled, units)
        out.superficial.append(s)
        out.pressure.append(p)
        out.mean_u.append(m)
    c = particles.contacts()
    out.contacts.append(
        (
            np.asarray(c["i"], np.int64),
            np.asarray(c["j"], np.int64),
            np.asarray(c["point"], float).reshape(-1, 3),
            np.asarray(c["force"], float).reshape(-1, 3),
        )
    )


def dataset(scene: Scene, num: DerivedNumerics, out: Outputs, parts_radius, parts_density, status: str):
    axis = ["x", "y", "z"]
    t = np.asarray(out.time)
    vec = lambda name, data, units, long: xr.Variable(
        ("time", "particle", "axis"),
        np.asarray(data).reshape(len(t), len(parts_radius), 3),
        {"units": units, "long_name": long},
    )
    data_vars = {
        "position": vec("position", out.position, "m", "particle centre position"),
        "velocity": vec("velocity", out.velocity, "m s-1", "particle velocity"),
        "angular_velocity": vec(
            "angular_velocity", out.angular_velocity, "rad s-1", "particle angular velocity"
        ),
        "hydrodynamic_force": vec(
            "hydrodynamic_force",
            out.force,
            "N",
            "hydrodynamic force on the particle (PSM momentum exchange, excess pressure)",
        ),
        "radius": xr.Variable(
            ("particle",), np.asarray(parts_radius), {"units": "m", "long_name": "particle radius"}
        ),
        "particle_density": xr.Variable(
            ("particle",), np.asarray(parts_density), {"units": "kg m-3", "long_name": "particle density"}
        ),
    }
    coords = {
        "time": ("time", t, {"units": "s", "long_name": "simulated time"}),
        "particle": ("particle", np.arange(len(parts_radius)), {"units": "1", "long_name": "particle index"}),
        "axis": ("axis", axis, {"long_name": "Cartesian axis"}),
    }
    if out.superficial:
        nz = num.grid_shape[2]
        coords["z_slice"] = (
            "z_slice",
            (np.arange(nz) + 0.5) * num.dx_m,
            {"units": "m", "long_name": "cell-centre height of the horizontal lattice slice"},
        )
        data_vars["superficial_velocity"] = xr.Variable(
            ("time", "z_slice"),
            np.asarray(out.superficial),
            {"units": "m s-1", "long_name": "superficial (Darcy) velocity (1/A) sum (1 - phi) u_z dx^2"},
        )
        data_vars["fluid_pressure"] = xr.Variable(
            ("time", "z_slice"),
            np.asarray(out.pressure),
            {
                "units": "Pa",
                "long_name": "mean excess pressure (rho - rho0) c_s^2 of the fluid part of the slice",
            },
        )
        data_vars["mean_fluid_velocity"] = xr.Variable(
            ("time", "z_slice", "axis"),
            np.asarray(out.mean_u),
            {"units": "m s-1", "long_name": "mean fluid velocity of the slice, weighted by 1 - phi"},
        )
        drop = imposed_pressure_drop(scene, t)
        if drop is not None:
            data_vars["imposed_pressure_drop"] = xr.Variable(
                ("time",),
                drop,
                {"units": "Pa", "long_name": "excess pressure of the first pressure face minus the second "
                 "(x_min ... z_max order; a ramp applied): the imposed drop"},
            )
    counts = np.array([len(c[0]) for c in out.contacts], dtype=np.int64)
    cat = lambda k, shape: np.concatenate([c[k] for c in out.contacts]) if out.contacts else np.zeros(shape)
    data_vars["contact_count"] = xr.Variable(
        ("time",),
        counts,
        {"units": "1", "long_name": "number of contacts at this time", "sample_dimension": "contact"},
    )
    data_vars["contact_i"] = xr.Variable(
        ("contact",),
        cat(0, (0,)).astype(np.int64),
        {"units": "1", "long_name": "particle index i of the contact"},
    )
    data_vars["contact_j"] = xr.Variable(
        ("contact",),
        cat(1, (0,)).astype(np.int64),
        {
            "units": "1",
            "long_name": "particle index j of the contact (j < 0: wall -1 - face, x-,x+,y-,y+,z-,z+)",
        },
    )
    data_vars["contact_point"] = xr.Variable(
        ("contact", "axis"), cat(2, (0, 3)).reshape(-1, 3), {"units": "m", "long_name": "contact point"}
    )
    data_vars["contact_force"] = xr.Variable(
        ("contact", "axis"),
        cat(3, (0, 3)).reshape(-1, 3),
        {"units": "N", "long_name": "contact force on i from j"},
    )
    attrs = {
        "title": f"run of scene {scene.name}",
        "box_lo": [0.0, 0.0, 0.0],
        "box_hi": [float(v) for v in scene.domain.size_m],
        "periodic": [int(v) for v in scene.domain.faces.periodic()],
        "gravity": [float(v) for v in scene.gravity_m_s2],
        "fluid_density": float(scene.fluid.density_kg_m3),
        "fluid_viscosity": float(num.fluid_viscosity_simulated_m2_s or scene.fluid.viscosity_m2_s),
        "numerics_json": json.dumps(num.as_dict(), default=str, sort_keys=True),
        "run_status": status,
        "run_warnings": json.dumps([message for _, message in out.warnings.values()]),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


# ------------------------------------------------------------------------------------------ stability
# a run whose time step was derived at a limit sits on it: its float32 state may read a few 1e-7 above
WARN_SLACK = 1.0 + 1e-3


def _warn(warned: dict[str, tuple[float, str]], kind: str, value: float, message: str) -> None:
    """Print a run warning to stderr once per kind (the first time) and keep the message of the
    largest value seen (``Outputs.warnings``: what the run file's ``run_warnings`` lists)."""
    prev = warned.get(kind)
    if prev is None:
        print(f"run: warning: {message}", file=sys.stderr)
    if prev is None or value > prev[0]:
        warned[kind] = (value, message)


def _check_fluid(
    coupled: CoupledStep, num: DerivedNumerics, t: float, warned: dict[str, tuple[float, str]]
) -> tuple[float, float]:
    """Raise RunError on NaN/Inf or too large a lattice velocity; warn once each when the lattice velocity
    or drho/rho pass their limits; return (|u|max lattice, max |drho|).
    One fused pass over the populations (``Fluid.check_state``), no moment fields."""
    st = coupled.fluid.check_state(solid=(coupled.solid.index, coupled.solid.phi))  # drho: fluid cells
    if st["bad_rho_cell"] is not None:
        c = np.array(st["bad_rho_cell"])
        raise RunError(
            "the fluid density is NaN/Inf",
            t,
            f"first at cell {tuple(int(v) for v in c)}, x = {((c + 0.5) * num.dx_m).tolist()} m",
            "the LBM went unstable: lower the time step (numerics.dt_s) or raise tau",
        )
    if st["bad_u_cell"] is not None:
        raise RunError("the fluid velocity is NaN/Inf", t, f"first at cell {st['bad_u_cell']}", "")
    umax = st["umax"]
    limit = num.limits["max_lattice_velocity"]
    if umax > MACH_STOP_FACTOR * limit:
        c = st["umax_cell"]
        raise RunError(
            f"lattice velocity {umax:.3g} (Mach {umax / math.sqrt(CS2):.3g}) exceeds {MACH_STOP_FACTOR:g} x "
            f"max_lattice_velocity = {MACH_STOP_FACTOR * limit:.3g}",
            t,
            f"cell {tuple(int(v) for v in c)}, x = {((np.array(c) + 0.5) * num.dx_m).tolist()} m",
            "lower numerics.dt_s or give a larger numerics.velocity_scale_m_s",
        )
    if umax > limit * WARN_SLACK:
        _warn(warned, "lattice_velocity", umax, f"lattice velocity reached {umax:.3g} (t = {t:.4g} s), above "
              f"max_lattice_velocity = {limit:g} (compressibility error grows as Ma^2)")
    drho = st["drho"]
    dlim = num.limits["max_density_variation"]
    if drho > dlim * WARN_SLACK:
        # the units module bounds the imposed pressure drop; a moving (fluidised) bed adds dynamic
        # pressure on top of it (default sweep: up to 3.5x the imposed drho/rho, the lifted bed's impact)
        _warn(warned, "density_variation", drho,
              f"density variation drho/rho reached {drho:.3g} (t = {t:.4g} s), above max_density_variation "
              f"= {dlim:g} (the compressibility error grows with it); lower numerics.dt_s to "
              f"<= {num.dt_s * math.sqrt(dlim / drho):.3g} s to bring it under the limit")
    return umax, drho


def _check_particles(particles, num: DerivedNumerics, units: Units | None, t: float) -> None:
    for name in ("position", "velocity", "angular_velocity"):
        a = getattr(particles, name)
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise RunError(
                f"particle {name} is NaN/Inf",
                t,
                f"particle #{i}",
                "lower the DEM step (numerics.dem_steps_per_contact) or check the contact law",
            )
    if units is not None and particles.n:
        speed = (
            np.linalg.norm(particles.velocity, axis=1)
            + np.linalg.norm(particles.angular_velocity, axis=1) * particles.radius
        )
        lat = units.to_lattice(speed, "velocity")
        limit = MACH_STOP_FACTOR * num.limits["max_lattice_velocity"]
        if lat.max() > limit:
            i = int(np.argmax(lat))
            raise RunError(
                f"particle surface speed {speed[i]:.3g} m/s = {lat[i]:.3g} lattice exceeds {limit:.3g}",
                t,
                f"particle #{i} at {particles.position[i].tolist()} m",
                "lower numerics.dt_s (or give numerics.velocity_scale_m_s)",
            )
    c = particles.contacts()
    if len(c["i"]):
        r = particles.radius
        ii, jj = np.asarray(c["i"]), np.asarray(c["j"])
        dmin = 2.0 * np.where(jj >= 0, np.minimum(r[ii], r[np.maximum(jj, 0)]), r[ii])
        frac = np.asarray(c["overlap"]) / dmin
        k = int(np.argmax(frac))
        if frac[k] > MAX_OVERLAP_FRACTION:
            other = (
                f"particle #{jj[k]}"
                if jj[k] >= 0
                else f"wall {('x-', 'x+', 'y-', 'y+', 'z-', 'z+')[-1 - jj[k]]}"
            )
            raise RunError(
                f"overlap {frac[k]:.1%} of the diameter exceeds {MAX_OVERLAP_FRACTION:.0%}",
                t,
                f"particle #{ii[k]} and {other} at {np.asarray(c['point'])[k].tolist()} m",
                "stiffen the contact (contact.*.kn_n_m) or lower the DEM step",
            )


# ----------------------------------------------------------------------------------------- checkpoint
def _save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _particle_state(particles) -> dict[str, Any]:
    return particles.state_dict()


def _restore_particles(particles, state):
    if isinstance(particles, KinematicParticles):
        particles.load_state_dict(state)
        return particles
    from solver.dem.system import DEM

    return DEM.from_state_dict(state)


# ------------------------------------------------------------------------------------------------ run
def run_scene(
    scene: Scene,
    out_path,
    threads: int | None = None,
    checkpoint=None,
    *,
    checkpoint_interval_s: float | None = None,
    check_every: int = CHECK_EVERY,
    progress_interval_s: float | None = None,
    stop_at_step: int | None = None,
    paraview_dir=None,
) -> Path | None:
    """Run ``scene`` and write the run netCDF to ``out_path`` (docs/architecture.md, "Run file").

    ``threads``: Numba threads (None: leave as set); ``checkpoint``: path to write/resume from;
    ``checkpoint_interval_s``: wall seconds between checkpoints (default 600, or
    ``$SANDBOIL_CHECKPOINT_INTERVAL``); ``check_every``: steps between stability checks;
    ``stop_at_step``: stop after that step with a checkpoint written and no run file, as a killed run
    would (for tests); ``paraview_dir``: also write a ParaView time series (particles and the fluid
    field: velocity, pressure, phi) at every output time (:mod:`solver.io.vtk`). Raises
    :class:`ConfigError` for a bad scene and :class:`RunError` when the run goes wrong (after writing
    the good part).
    """
    if threads:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    out_path = Path(out_path)
    config = scene.model_dump(mode="json")
    chash = config_hash(config)
    if checkpoint_interval_s is None:
        env = os.environ.get("SANDBOIL_CHECKPOINT_INTERVAL")
        try:
            checkpoint_interval_s = CHECKPOINT_INTERVAL_S if env is None else float(env)
        except ValueError:
            checkpoint_interval_s = float("nan")
        if not checkpoint_interval_s >= 0:
            raise ConfigError([f"$SANDBOIL_CHECKPOINT_INTERVAL = {env!r}: wall seconds between checkpoints "
                               "must be a number >= 0 (0: every step); unset it for the default "
                               f"{CHECKPOINT_INTERVAL_S:g} s"])
    elif not checkpoint_interval_s >= 0:
        raise ConfigError([f"checkpoint_interval_s = {checkpoint_interval_s}: must be >= 0 wall seconds"])
    num, units, coupled, particles = build(scene, out_path, threads)
    radius, density = particles.radius.copy(), particles.density.copy()
    fluid_run = coupled is not None
    total = num.lbm_steps if fluid_run else num.dem_steps
    dt = num.dt_s if fluid_run else num.dem_dt_s
    every = num.output_every_steps
    out = Outputs()
    step = 0
    ckpt = Path(checkpoint) if checkpoint else None
    if ckpt is not None and ckpt.exists():
        with open(ckpt, "rb") as fh:
            state = pickle.load(fh)
        if state.get("config_sha256") != chash:
            raise ConfigError(
                [
                    f"checkpoint {ckpt} belongs to another scene (config hash "
                    f"{str(state.get('config_sha256'))[:12]} != {chash[:12]}); delete it or give "
                    "another --checkpoint path"
                ]
            )
        step, out = state["step"], state["outputs"]
        if not hasattr(out, "warnings"):  # a checkpoint written before run warnings were kept
            out.warnings = {}
        particles = _restore_particles(particles, state["particles"])
        if fluid_run:
            coupled.particles = particles
            if "aa_state" in state:  # the raw AA storage and parity: the same steps as without the stop
                coupled.fluid.load_aa_state(*state["aa_state"])
            else:  # a checkpoint written before the AA state was kept: natural populations
                coupled.fluid.load_populations(state["populations"])
            coupled.fluid.time = state["fluid_time"]
            coupled.load_state(state["coupling"])
        print(f"run: resumed from {ckpt} at step {step}/{total}", file=sys.stderr)

    def save_ckpt():
        payload = {
            "config_sha256": chash,
            "step": step,
            "outputs": out,
            "particles": _particle_state(particles),
        }
        if fluid_run:
            payload.update(
                aa_state=coupled.fluid.aa_state(),
                fluid_time=coupled.fluid.time,
                coupling=coupled.state(),
            )
        _save_checkpoint(ckpt, payload)

    def write(status: str) -> Path:
        return write_netcdf_atomic(dataset(scene, num, out, radius, density, status), out_path, config=config)

    from solver.progress import Progress

    n_cells = int(np.prod(num.grid_shape)) if fluid_run else 0
    series = None
    if paraview_dir is not None:
        from solver.io.vtk import ParaViewSeries

        series = ParaViewSeries(paraview_dir)
    last_ckpt = _time.monotonic()
    try:
        if step == 0:
            _check_particles(particles, num, units, 0.0)
            if fluid_run:
                _check_fluid(coupled, num, 0.0, out.warnings)
            record(out, 0.0, particles, coupled, units)
            if series is not None:
                series.write_state(0.0, coupled, particles, units, step=0)
        with Progress(
            total_steps=total,
            n_cells=n_cells,
            end_time_s=scene.run.duration_s,
            start_step=step,
            interval_s=progress_interval_s,
            label=f"run {scene.name}",
        ) as progress:
            while step < total:
                if fluid_run:
                    if num.face_ramps:
                        apply_face_ramps(coupled.fluid, num.face_ramps, step)
                    coupled.step()
                    step += 1
                else:
                    n = min(check_every, every - step % every, total - step)
                    particles.step(n)
                    step += n
                t = step * dt
                output_due = step % every == 0
                umax = drho = math.nan
                if fluid_run and not np.all(np.isfinite(coupled.force)):
                    bad = int(np.nonzero(~np.isfinite(coupled.force).all(axis=1))[0][0])
                    raise RunError(
                        "the hydrodynamic force is NaN/Inf",
                        t,
                        f"particle #{bad} at {particles.position[bad].tolist()} m",
                        "the LBM went unstable: lower numerics.dt_s or raise tau",
                    )
                if output_due or step % check_every == 0 or step == total or progress.due(step):
                    _check_particles(particles, num, units, t)
                    if fluid_run:
                        umax, drho = _check_fluid(coupled, num, t, out.warnings)
                        umax = float(units.to_physical(umax, "velocity"))
                if output_due:
                    record(out, t, particles, coupled, units)
                    if series is not None:
                        series.write_state(t, coupled, particles, units, step=step)
                progress.update(step, time_s=t, max_velocity_m_s=umax, drho_rho=drho)
                if ckpt is not None and (
                    _time.monotonic() - last_ckpt > checkpoint_interval_s or step == stop_at_step
                ):
                    save_ckpt()
                    last_ckpt = _time.monotonic()
                if stop_at_step is not None and step >= stop_at_step:
                    return None
    except RunError as exc:
        # keep only outputs at or before the last good one (all recorded outputs passed the checks)
        write(f"stopped: {exc}")
        raise
    path = write("complete")
    if ckpt is not None and ckpt.exists():
        ckpt.unlink()
    return path
