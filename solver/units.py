"""The one place where physical and lattice units meet.

Lattice units: ``dx = dt = 1`` and reference density ``rho = 1`` (MISSION eqs. 9–11, ``c_s^2 = 1/3``).
:class:`Units` converts any quantity by its dimensions ``M^a L^b T^c`` with ``M = rho dx^3``,
``L = dx``, ``T = dt``. :func:`derive_numerics` turns a validated scene into every derived number a
run uses — dx, dt, tau, lattice viscosity, lattice body force, largest lattice velocity, the density
variation implied by the imposed pressure drop, particle Reynolds and Stokes numbers, the contact time
and the DEM step — and refuses a scene that cannot run stably or accurately, with every violation at
once, each naming the field, the value, the limit and a fix with numbers.

Why the pressure drop binds (MISSION, "Consequences"): the LBM carries pressure as density,
``p = c_s^2 rho``, so a drop ``dp`` needs ``drho/rho = dp / (rho c_s^2) = 3 dp dt^2 / (rho dx^2)``.
Keeping that below a few percent bounds ``dt``; with water's viscosity that forces ``tau`` towards
1/2, so a seepage scene either refines ``dx`` or scales the viscosity (``viscosity_scaling: to_tau``),
which leaves the critical gradient (a force balance) unchanged and stretches the time scales.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from solver.config import ConfigError, Scene
from solver.limits import ActiveLimits, limits_for

__all__ = [
    "Units",
    "DerivedNumerics",
    "derive_numerics",
    "contact_time",
    "damping_from_restitution",
    "terminal_velocity",
    "kozeny_carman_permeability",
]

CS2 = 1.0 / 3.0  # lattice speed of sound squared, MISSION eq. 11

DIMENSIONS: dict[str, tuple[int, int, int]] = {
    # kind: (mass, length, time) exponents
    "length": (0, 1, 0),
    "time": (0, 0, 1),
    "velocity": (0, 1, -1),
    "acceleration": (0, 1, -2),
    "mass": (1, 0, 0),
    "density": (1, -3, 0),
    "force": (1, 1, -2),
    "torque": (1, 2, -2),
    "momentum": (1, 1, -1),
    "pressure": (1, -1, -2),
    "force_density": (1, -2, -2),
    "viscosity": (0, 2, -1),
    "angular_velocity": (0, 0, -1),
}


@dataclass(frozen=True)
class Units:
    """Physical <-> lattice conversion for spacing ``dx_m``, step ``dt_s``, density ``rho_kg_m3``."""

    dx_m: float
    dt_s: float
    rho_kg_m3: float

    def scale(self, kind: str) -> float:
        """Physical value of one lattice unit of ``kind``."""
        try:
            a, b, c = DIMENSIONS[kind]
        except KeyError:
            raise ValueError(f"unknown quantity kind {kind!r}; known: {', '.join(DIMENSIONS)}") from None
        mass = self.rho_kg_m3 * self.dx_m**3
        return mass**a * self.dx_m**b * self.dt_s**c

    def to_lattice(self, value, kind: str):
        return np.asarray(value, dtype=float) / self.scale(kind) if np.ndim(value) else value / self.scale(
            kind)

    def to_physical(self, value, kind: str):
        return np.asarray(value, dtype=float) * self.scale(kind) if np.ndim(value) else value * self.scale(
            kind)

    def lattice_density(self, excess_pressure_pa: float) -> float:
        """Lattice density carrying an excess pressure: ``rho = 1 + p / c_s^2`` (MISSION eq. 11)."""
        return 1.0 + self.to_lattice(excess_pressure_pa, "pressure") / CS2

    def excess_pressure_pa(self, lattice_rho):
        return self.to_physical((np.asarray(lattice_rho) - 1.0) * CS2, "pressure")


# ----------------------------------------------------------------------------------- contact physics
# one source for the contact law's derived numbers: the DEM's own (no-tension restitution, eqs. 1-4)
from solver.dem.contact_law import contact_time, damping_from_restitution  # noqa: E402


# ------------------------------------------------------------------------------- velocity estimates
def terminal_velocity(d: float, rho_p: float, rho_f: float, nu: float, g: float) -> float:
    """Settling velocity with the Schiller–Naumann drag, ``Cd = 24/Re (1 + 0.15 Re^0.687)`` (Re < 1000),
    ``Cd = 0.44`` above (Clift, Grace & Weber 1978). Fixed-point on the force balance."""
    if rho_p <= rho_f or g == 0:
        return 0.0
    v = (rho_p - rho_f) * g * d**2 / (18.0 * rho_f * nu)  # Stokes
    for _ in range(200):
        re = max(v * d / nu, 1e-12)
        cd = 24.0 / re * (1.0 + 0.15 * re**0.687) if re < 1000 else 0.44
        v_new = math.sqrt(4.0 / 3.0 * (rho_p - rho_f) / rho_f * g * d / cd)
        if abs(v_new - v) < 1e-10 * v_new:
            return v_new
        v = 0.5 * (v + v_new)
    return v


def kozeny_carman_permeability(d: float, porosity: float) -> float:
    """``k = d^2 n^3 / (180 (1 - n)^2)`` (Carman 1937)."""
    n = porosity
    return d**2 * n**3 / (180.0 * (1.0 - n) ** 2)


# ------------------------------------------------------------------------------------- particle info
@dataclass(frozen=True)
class ParticleSummary:
    count: int
    d_min: float
    d_max: float
    rho_min: float
    rho_max: float
    any_free: bool
    bed_height: float | None  # packed beds only
    porosity: float | None


def summarise_particles(scene: Scene) -> tuple[ParticleSummary | None, list[str]]:
    p = scene.particles
    if p.spheres is not None:
        if not p.spheres:
            return None, []
        d = [s.diameter_m for s in p.spheres]
        r = [s.density_kg_m3 for s in p.spheres]
        free = any(not s.fixed for s in p.spheres)
        return ParticleSummary(len(d), min(d), max(d), min(r), max(r), free, None, None), []
    if p.pack is not None:
        pk = p.pack
        d0, s = pk.diameter_m, pk.diameter_spread
        rho = pk.particle_density_kg_m3
        # bed height estimate from a random close packing, n = 0.4
        area = pk.box_m[0] * pk.box_m[1]
        h = pk.n_particles * math.pi / 6 * d0**3 / (0.6 * area)
        return ParticleSummary(pk.n_particles, d0 * (1 - s), d0 * (1 + s), rho, rho, True, h, 0.4), []
    path = Path(p.packing_file)
    if not path.exists():
        return None, [
            f"particles.packing_file = {str(path)!r}: file not found; run `python -m solver pack` first "
            "or give particles.pack to pack on demand"
        ]
    import xarray as xr

    from solver.io.netcdf import require_netcdf

    where = f"particles.packing_file = {str(path)!r}"
    try:
        require_netcdf(path, "netCDF packing (python -m solver pack writes one)")
        with xr.open_dataset(path) as ds:
            missing = [v for v in ("position", "radius", "particle_density") if v not in ds]
            if missing:
                return None, [f"{where}: lacks {missing}: not a packing file of `python -m solver pack`"]
            if "time" in ds.dims:
                return None, [f"{where} is a run file (a time series), not a packing: give the packing "
                              "`python -m solver pack` wrote (a run's particles at one time: write them "
                              "as one with python -m solver pack's format, docs/architecture.md)"]
            radius = ds["radius"].values
            rho = ds["particle_density"].values
            h = float(ds.attrs.get("bed_height_m", np.nan))
            n = float(ds.attrs.get("porosity_bulk", np.nan))
    except (OSError, ValueError) as exc:
        return None, [f"{where}: {exc}; give the file `python -m solver pack` wrote"]
    return (
        ParticleSummary(
            len(radius), 2 * radius.min(), 2 * radius.max(), rho.min(), rho.max(), True,
            h if np.isfinite(h) else None, n if np.isfinite(n) else None,
        ),
        [],
    )


# -------------------------------------------------------------------------------------- derivation
@dataclass
class DerivedNumerics:
    """Every number a run derives from its scene, in physical and lattice units."""

    solve_fluid: bool
    grid_shape: tuple[int, int, int] | None = None
    dx_m: float | None = None
    dt_s: float | None = None
    cells_per_diameter: float | None = None
    tau: float | None = None
    lattice_viscosity: float | None = None
    fluid_viscosity_physical_m2_s: float | None = None
    fluid_viscosity_simulated_m2_s: float | None = None
    viscosity_scale_factor: float = 1.0
    lattice_body_force: tuple[float, float, float] | None = None
    velocity_scale_m_s: float | None = None
    velocity_scale_source: str = ""
    max_lattice_velocity: float | None = None
    lattice_mach: float | None = None
    pressure_drop_pa: float = 0.0
    density_variation: float | None = None
    face_lattice_density: dict[str, float] = field(default_factory=dict)
    # ramped pressure faces: name -> [start step, end step, lattice density at start, at end]; the
    # density is linear in the step number between them (solver/coupling/run.py sets it every step)
    face_ramps: dict[str, list[float]] = field(default_factory=dict)
    particle_reynolds: float | None = None
    stokes_number: float | None = None
    contact_time_pp_s: float | None = None
    contact_time_pw_s: float | None = None
    damping_pp_n_s_m: float | None = None
    damping_pw_n_s_m: float | None = None
    dem_dt_s: float | None = None
    dem_substeps: int = 1
    dem_steps_per_contact: float | None = None
    remap_displacement_cells: float = 0.0
    lbm_steps: int | None = None
    dem_steps: int | None = None
    output_every_steps: int | None = None
    limits: dict[str, float] = field(default_factory=dict)
    dt_bound_by: str = ""

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["grid_shape"] = list(self.grid_shape) if self.grid_shape else None
        return d

    fluid_density_kg_m3: float = 1000.0

    @property
    def units(self) -> Units:
        return Units(self.dx_m, self.dt_s, self.fluid_density_kg_m3)


ROWS = [
    # (attribute, label, unit, format)
    ("grid_shape", "lattice cells (nx, ny, nz)", "", "{}"),
    ("dx_m", "lattice spacing dx", "m", "{:.4g}"),
    ("cells_per_diameter", "cells per smallest diameter", "", "{:.3g}"),
    ("dt_s", "LBM time step dt", "s", "{:.4g}"),
    ("dt_bound_by", "dt chosen by", "", "{}"),
    ("tau", "relaxation time tau", "lattice", "{:.5g}"),
    ("lattice_viscosity", "lattice viscosity", "lattice", "{:.4g}"),
    ("fluid_viscosity_physical_m2_s", "fluid viscosity (real)", "m^2/s", "{:.4g}"),
    ("fluid_viscosity_simulated_m2_s", "fluid viscosity (simulated)", "m^2/s", "{:.4g}"),
    ("viscosity_scale_factor", "viscosity scale factor", "", "{:.4g}"),
    ("lattice_body_force", "lattice body force", "lattice", "{}"),
    ("velocity_scale_m_s", "velocity scale", "m/s", "{:.4g}"),
    ("velocity_scale_source", "velocity scale from", "", "{}"),
    ("max_lattice_velocity", "largest lattice velocity", "lattice", "{:.4g}"),
    ("lattice_mach", "lattice Mach number", "", "{:.4g}"),
    ("pressure_drop_pa", "imposed pressure drop (largest)", "Pa", "{:.4g}"),
    ("density_variation", "density variation drho/rho", "", "{:.4g}"),
    ("particle_reynolds", "particle Reynolds number", "", "{:.4g}"),
    ("stokes_number", "Stokes number", "", "{:.4g}"),
    ("contact_time_pp_s", "contact time particle-particle", "s", "{:.4g}"),
    ("contact_time_pw_s", "contact time particle-wall", "s", "{:.4g}"),
    ("damping_pp_n_s_m", "dashpot cn particle-particle", "N s/m", "{:.4g}"),
    ("damping_pw_n_s_m", "dashpot cn particle-wall", "N s/m", "{:.4g}"),
    ("dem_dt_s", "DEM time step", "s", "{:.4g}"),
    ("dem_substeps", "DEM substeps per LBM step", "", "{}"),
    ("dem_steps_per_contact", "DEM steps per contact time", "", "{:.4g}"),
    ("remap_displacement_cells", "phi re-mapped after a displacement of", "cells", "{:.3g}"),
    ("lbm_steps", "LBM steps in run", "", "{}"),
    ("dem_steps", "DEM steps in run", "", "{}"),
    ("output_every_steps", "output every (LBM or DEM) steps", "", "{}"),
]


def render_table(num: DerivedNumerics) -> str:
    lines = []
    for attr, label, unit, fmt in ROWS:
        value = getattr(num, attr)
        if value is None or value == "":
            continue
        text = fmt.format(tuple(value) if isinstance(value, list) else value)
        lines.append(f"  {label:<36} {text:>24} {unit}")
    for name, (s0, s1, r0, r1) in num.face_ramps.items():
        dt = num.dt_s or 0.0
        label, text = f"pressure ramp {name}", f"rho {r0:.6g} -> {r1:.6g}"
        lines.append(f"  {label:<36} {text:>24} lattice, t = {s0 * dt:.4g} ... {s1 * dt:.4g} s "
                     f"(steps {s0:.0f} ... {s1:.0f})")
    lines.append("  limits used: " + ", ".join(f"{k}={v:g}" for k, v in num.limits.items()))
    return "\n".join(lines)


def _face_pressure(face, rho_f: float, g: float, t: float = 0.0) -> float | None:
    """Excess pressure of a pressure face at time ``t`` (its ramp applied), None for other faces."""
    if face.kind != "pressure":
        return None
    return face.value_at(t, rho_f, g)


def largest_pressure_drop(scene: Scene, rho_f: float, g: float) -> float:
    """The largest difference between pressure faces over the run. Ramps are linear between their
    start and end, so the difference is piecewise linear in time and its largest value lies at t = 0 or
    at a ramp's start or end."""
    faces = [f for _, f in scene.domain.faces.items() if f.kind == "pressure"]
    if not faces:
        return 0.0
    times = {0.0} | {t for f in faces if f.ramp is not None for t in (f.ramp.start_s, f.ramp.end_s)}
    drops = [0.0]
    for t in sorted(times):
        p = [f.value_at(t, rho_f, g) for f in faces]
        drops.append(max(p) - min(p))
    return max(drops)


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def derive_numerics(scene: Scene) -> DerivedNumerics:
    """Derive all numerics of ``scene``; raise :class:`ConfigError` listing every violation."""
    errors: list[str] = []
    nm = scene.numerics
    lim: ActiveLimits = limits_for(nm.collision, nm.limits)
    out = DerivedNumerics(solve_fluid=scene.solve_fluid, limits=asdict(lim))
    out.fluid_density_kg_m3 = scene.fluid.density_kg_m3
    rho_f = scene.fluid.density_kg_m3
    nu_phys = scene.fluid.viscosity_m2_s
    g = float(np.linalg.norm(scene.gravity_m_s2))
    parts, perr = summarise_particles(scene)
    errors += perr

    # ---- contact (DEM) ---------------------------------------------------------------------------
    tc = math.inf
    if parts is not None:
        m_min = scene_mass(parts.d_min, parts.rho_min)
        for which, law, m_eff in (
            ("particle_particle", scene.contact.particle_particle, m_min / 2.0),
            ("particle_wall", scene.contact.particle_wall, m_min),
        ):
            cn = law.damping_n_s_m
            if cn is None:
                try:
                    cn = damping_from_restitution(law.restitution, law.kn_n_m, m_eff)
                except ValueError as exc:
                    errors.append(f"contact.{which}.restitution = {law.restitution:g}: {exc}")
                    continue
            try:
                t = contact_time(law.kn_n_m, cn, m_eff)
            except ValueError:
                t = math.inf
            if not math.isfinite(t):
                errors.append(
                    f"contact.{which}.damping_n_s_m = {cn:.3g} N s/m: overdamped (no contact oscillation, "
                    f"cn >= 2 sqrt(m kn) = {2 * math.sqrt(m_eff * law.kn_n_m):.3g}); lower the damping or "
                    "give a restitution coefficient"
                )
            short = "pp" if which == "particle_particle" else "pw"
            setattr(out, f"contact_time_{short}_s", t)
            setattr(out, f"damping_{short}_n_s_m", cn)
            tc = min(tc, t)
        if nm.dem_steps_per_contact < lim.min_dem_steps_per_contact:
            errors.append(
                f"numerics.dem_steps_per_contact = {nm.dem_steps_per_contact:g}: below the safe minimum "
                f"{lim.min_dem_steps_per_contact:g} steps per contact time; raise it to >= "
                f"{lim.min_dem_steps_per_contact:g}"
            )
    dem_dt_target = tc / nm.dem_steps_per_contact if math.isfinite(tc) else None

    if not scene.solve_fluid:
        if dem_dt_target is None:
            errors.append(
                "solve_fluid is false but there are no particles: nothing to simulate; add particles"
            )
        else:
            out.dem_dt_s = dem_dt_target
            out.dem_steps_per_contact = nm.dem_steps_per_contact
            out.dem_steps = math.ceil(scene.run.duration_s / dem_dt_target)
            out.output_every_steps = max(1, round(scene.run.output_interval_s / dem_dt_target))
        if errors:
            raise ConfigError(errors)
        return out

    # ---- resolution --------------------------------------------------------------------------------
    if nm.dx_m is not None:
        dx = nm.dx_m
    elif parts is None:
        # no particles, or a packing file that could not be read (its error, ``perr``, is in ``errors``
        # already: the diameter is then unknown, not missing, and a second message would mislead)
        raise ConfigError(
            errors
            + ([] if perr else [
                f"numerics.cells_per_diameter = {nm.cells_per_diameter:g}: the scene has no particles to "
                "take a diameter from; give numerics.dx_m instead"
            ])
        )
    else:
        dx = parts.d_min / nm.cells_per_diameter
    out.dx_m = dx
    shape = []
    for axis, length in zip("xyz", scene.domain.size_m, strict=True):
        n = length / dx
        if abs(n - round(n)) > 1e-6 * max(n, 1.0) or round(n) < 1:
            lo, hi = max(1, math.floor(n)), max(1, math.ceil(n))
            errors.append(
                f"domain.size_m[{axis}] = {length:g} m is not a whole number of cells of dx = {dx:.4g} m "
                f"({n:.3f} cells); use {lo * dx:.6g} m or {hi * dx:.6g} m"
            )
        shape.append(max(1, round(n)))
    out.grid_shape = tuple(shape)
    if parts is not None:
        out.cells_per_diameter = parts.d_min / dx
        if out.cells_per_diameter < lim.min_cells_per_diameter:
            errors.append(
                f"numerics resolution gives {out.cells_per_diameter:.3g} cells per smallest diameter "
                f"({parts.d_min:g} m at dx = {dx:.4g} m): below the minimum {lim.min_cells_per_diameter:g}; "
                f"set numerics.cells_per_diameter >= {lim.min_cells_per_diameter:g} or numerics.dx_m <= "
                f"{parts.d_min / lim.min_cells_per_diameter:.4g} m"
            )

    # ---- pressure drop -----------------------------------------------------------------------------
    dp = largest_pressure_drop(scene, rho_f, g)
    out.pressure_drop_pa = dp

    # ---- velocity scale (depends on the simulated viscosity) ---------------------------------------
    def velocity_scale(nu: float) -> tuple[float, str]:
        if nm.velocity_scale_m_s is not None:
            return nm.velocity_scale_m_s, "numerics.velocity_scale_m_s"
        cands: list[tuple[float, str]] = []
        for name, f in scene.domain.faces.items():
            if f.kind == "wall":
                cands.append((float(np.linalg.norm(f.velocity_m_s)), f"moving wall {name}"))
        if parts is not None and parts.any_free:
            vt = terminal_velocity(parts.d_max, parts.rho_max, rho_f, nu, g)
            cands.append((vt, "terminal settling velocity (Schiller-Naumann)"))
        a = float(np.linalg.norm(scene.fluid.body_acceleration_m_s2))
        size = scene.domain.size_m
        periodic = scene.domain.faces.periodic()
        if a > 0:
            if parts is not None and parts.count > 0:
                vol = size[0] * size[1] * size[2]
                u = rho_f * a * vol / (3 * math.pi * rho_f * nu * parts.d_min * parts.count)
                cands.append((u, "Stokes drag balance of the body force"))
            else:
                bounded = [s for s, p in zip(size, periodic, strict=True) if not p]
                h = min(bounded) if bounded else max(size)
                cands.append((a * h**2 / (8 * nu), "Poiseuille peak of the body force"))
        if dp > 0 and parts is not None and parts.bed_height:
            n = parts.porosity or 0.4
            k = kozeny_carman_permeability(parts.d_min, n)
            i = dp / (rho_f * g * parts.bed_height) if g > 0 else 0.0
            cands.append((k * i * g / nu / n, "Kozeny-Carman interstitial seepage velocity"))
        elif dp > 0:
            faces = scene.domain.faces
            axis = next(i for i, a in enumerate("xyz") if getattr(faces, f"{a}_min").kind == "pressure"
                        or getattr(faces, f"{a}_max").kind == "pressure")
            across = [s for j, (s, p) in enumerate(zip(size, periodic, strict=True)) if j != axis and not p]
            h = min(across) if across else size[axis]
            u = dp / size[axis] * h**2 / (8 * rho_f * nu)
            cands.append((u, "Poiseuille peak of the pressure drop"))
        if not cands or max(c[0] for c in cands) == 0:
            return 0.0, "no flow driver"
        return max(cands)

    # ---- time step -----------------------------------------------------------------------------------
    def largest_dt(nu: float) -> tuple[float, str]:
        u, _ = velocity_scale(nu)
        bounds = [((lim.tau_max - 0.5) * dx**2 / (3 * nu), "tau_max")]
        if u > 0:
            bounds.append((lim.max_lattice_velocity * dx / u, "max lattice velocity"))
        if dp > 0:
            dt_drho = dx * math.sqrt(lim.max_density_variation * rho_f / (3 * dp))
            bounds.append((dt_drho, "max density variation"))
        return min(bounds)

    def scaled_viscosity(dt: float) -> float:
        if nm.viscosity_scaling == "to_tau":
            return max(nu_phys, (nm.tau_target - 0.5) * CS2 * dx**2 / dt)
        return nu_phys

    if nm.dt_s is not None:
        dt, bound = nm.dt_s, "numerics.dt_s"
    elif nm.tau is not None:
        dt, bound = (nm.tau - 0.5) * dx**2 / (3 * nu_phys), "numerics.tau"
    else:
        # with viscosity scaling the speeds depend on the simulated viscosity, which depends on dt:
        # iterate dt <- largest_dt(nu_sim(dt)) to its fixed point (monotone, converges in a few steps)
        dt, bound = largest_dt(nu_phys)
        for _ in range(60):
            dt_new, bound = largest_dt(scaled_viscosity(dt))
            if abs(dt_new - dt) <= 1e-12 * dt:
                break
            dt = math.sqrt(dt * dt_new)
        dt = min(dt, largest_dt(scaled_viscosity(dt))[0])
    out.dt_s, out.dt_bound_by = dt, bound

    nu_sim = scaled_viscosity(dt)
    nu_lat = nu_sim * dt / dx**2
    tau = 0.5 + nu_lat / CS2
    out.tau, out.lattice_viscosity = tau, nu_lat
    out.fluid_viscosity_physical_m2_s, out.fluid_viscosity_simulated_m2_s = nu_phys, nu_sim
    out.viscosity_scale_factor = nu_sim / nu_phys
    u_scale, src = velocity_scale(nu_sim)
    out.velocity_scale_m_s, out.velocity_scale_source = u_scale, src
    units = Units(dx, dt, rho_f)
    out.max_lattice_velocity = units.to_lattice(u_scale, "velocity")
    out.lattice_mach = out.max_lattice_velocity / math.sqrt(CS2)
    out.lattice_body_force = tuple(float(units.to_lattice(a, "acceleration"))
                                   for a in scene.fluid.body_acceleration_m_s2)
    out.density_variation = dp / (rho_f * CS2) / units.scale("velocity") ** 2
    for name, f in scene.domain.faces.items():
        p = _face_pressure(f, rho_f, g)
        if p is not None:
            out.face_lattice_density[name] = units.lattice_density(p)
            if f.ramp is not None:
                r = f.ramp
                out.face_ramps[name] = [r.start_s / dt, r.end_s / dt, units.lattice_density(p),
                                        units.lattice_density(_face_pressure(f, rho_f, g, r.end_s))]
    if parts is not None:
        out.particle_reynolds = u_scale * parts.d_max / nu_sim
        out.stokes_number = parts.rho_max / rho_f * out.particle_reynolds / 9.0

    # ---- refusals --------------------------------------------------------------------------------------
    slack = 1.0 + 1e-9  # a step derived at a limit sits on it, not beyond
    if tau * slack < lim.tau_min:
        need_nu = (lim.tau_min - 0.5) * CS2 * dx**2 / dt
        dx_fix = dx * (tau - 0.5) / (lim.tau_min - 0.5)
        if nm.viscosity_scaling == "to_tau" and nm.dt_s is None and nm.tau is None:
            # the viscosity is scaled to tau_target: that is what to raise
            fix = f"raise numerics.tau_target (now {nm.tau_target:g}) to >= {lim.tau_min:g}"
        else:
            fix = (f"raise fluid.viscosity_m2_s to >= {need_nu:.3g} m^2/s or set numerics.viscosity_scaling: "
                   f"to_tau (factor {need_nu / nu_phys:.3g}), or lower the lattice spacing to dx <= "
                   f"{dx_fix:.3g} m")
        errors.append(
            f"numerics: tau = {tau:.6g} (fluid.viscosity_m2_s = {nu_phys:.3g} m^2/s at dx = {dx:.4g} m, "
            f"dt = {dt:.4g} s) is below tau_min = {lim.tau_min:g} for {nm.collision}; {fix}"
        )
    if tau > lim.tau_max * slack:
        errors.append(
            f"numerics: tau = {tau:.4g} is above tau_max = {lim.tau_max:g} for {nm.collision} (wall "
            f"location and drag depend on tau); lower numerics.dt_s/tau to dt <= "
            f"{(lim.tau_max - 0.5) * CS2 * dx**2 / nu_sim:.3g} s"
            + (", or use numerics.collision: TRT" if nm.collision == "BGK" else
               ", or a coarser lattice (numerics.cells_per_diameter or numerics.dx_m)")
        )
    if out.max_lattice_velocity > lim.max_lattice_velocity * slack:
        errors.append(
            f"numerics: largest lattice velocity {out.max_lattice_velocity:.3g} ({src}: {u_scale:.3g} m/s "
            f"at dt = {dt:.4g} s, dx = {dx:.4g} m) exceeds max_lattice_velocity = "
            f"{lim.max_lattice_velocity:g}; lower numerics.dt_s to <= "
            f"{lim.max_lattice_velocity * dx / u_scale:.3g} s (or omit dt_s/tau to derive it)"
        )
    if out.density_variation > lim.max_density_variation * slack:
        dt_fix = dx * math.sqrt(lim.max_density_variation * rho_f / (3 * dp))
        errors.append(
            f"domain.faces: pressure drop {dp:.4g} Pa gives drho/rho = {out.density_variation:.3g} at "
            f"dt = {dt:.4g} s, dx = {dx:.4g} m, above max_density_variation = "
            f"{lim.max_density_variation:g}; lower the time step to dt <= {dt_fix:.3g} s (omit "
            f"numerics.dt_s/tau to derive it) or the pressure drop to <= "
            f"{lim.max_density_variation * rho_f * CS2 * units.scale('velocity') ** 2:.3g} Pa"
        )

    # ---- DEM subcycling -------------------------------------------------------------------------------
    if dem_dt_target is not None:
        sub = max(1, math.ceil(dt / dem_dt_target - 1e-9))
        out.dem_substeps = sub
        out.dem_dt_s = dt / sub
        out.dem_steps_per_contact = tc / out.dem_dt_s
    out.remap_displacement_cells = float(nm.remap_displacement_cells)
    out.lbm_steps = math.ceil(scene.run.duration_s / dt - 1e-9)
    out.dem_steps = out.lbm_steps * out.dem_substeps
    out.output_every_steps = max(1, round(scene.run.output_interval_s / dt))
    if abs(out.output_every_steps * dt - scene.run.output_interval_s) > 0.01 * scene.run.output_interval_s:
        pass  # reported: the output interval is rounded to whole LBM steps
    if errors:
        raise ConfigError(errors)
    return out


def scene_mass(d: float, rho: float) -> float:
    return rho * math.pi / 6.0 * d**3
