"""The validation cases of the accuracy workflow, each a real solver run at one setting.

``run_case(name, settings) -> dict`` returns at least ``error`` (relative, against the reference),
``wall_s`` (time of the solver steps after the first, JIT-warm-up step) and ``cell_updates`` (lattice
cell updates; for DEM cases particle updates). Stability cases add ``unstable`` and what they measure.

References
----------
- drag: Zick & Homsy (1982), J. Fluid Mech. 115, 13-26, Table 2 (simple cubic array), the driving as in
  tests/coupling/test_validation.py: body force g on every cell, K = g L^3 / (6 pi nu a U), U superficial.
- permeability: Kozeny-Carman for a random periodic packing (Carman 1937; Bear 1972 eq. 5.10.18).
- poiseuille: u(y) = F y (H - y) / (2 nu) with half-way bounce-back walls (Krueger et al. 2017, sec. 5.3).
- restitution: the exact no-tension linear spring-dashpot restitution (Schwager & Poeschel 2007), which
  ``ContactLaw(restitution=e)`` targets; error |e_measured / e - 1|.
- stability_lbm: 3-D Taylor-Green vortex (Taylor & Green 1937); without forcing its kinetic energy can
  only decay, so growth (> 5 %), a doubled peak velocity, or NaN/Inf marks the run unstable.
- pressure_channel: a channel between two pressure faces (walls across); the LBM carries pressure as
  density, so the flux per unit drop changes with drho/rho: the mass flux follows the incompressible
  law (mu = rho nu), the volume (Darcy) velocity u = m / rho falls by ~ drho / (2 rho), the mean excess
  density. Error against the same channel at drho/rho = 1e-4 (linear regime), so that it is the error
  drho causes (Krueger et al. 2017, sec. 4.5).
- coupled_substeps: a sphere settling onto the floor of a closed box of fluid (the coupled solver,
  solver.coupling.run.build) at n DEM substeps per LBM step; error = max_t |z(t) - z_ref(t)| / d against
  the same run at ``reference_substeps`` (self-convergence: no closed form for the lubricated impact).
- stability_dem: undamped frictionless gas (velocity Verlet on a linear spring is stable for
  omega dt < 2, i.e. dt / t_c < 2 / pi; Allen & Tildesley 1987): energy error max|E - E0| / KE0.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import time

import numpy as np

from solver.coupling.solid_fraction import map_solid
from solver.dem import DEM, Box, ContactLaw, Particles
from solver.lbm import Fluid

__all__ = ["CASES", "ZICK_HOMSY_SC", "grid", "run_case", "run_grid"]

ZICK_HOMSY_SC = {0.125: 4.292, 0.216: 7.442}  # Zick & Homsy (1982) Table 2, K for simple cubic
WALLS_Z = {"z-": ("wall", (0.0, 0.0, 0.0)), "z+": ("wall", (0.0, 0.0, 0.0))}
ENERGY_GROWTH = 1.05  # TGV energy ratio that marks growth
CS2 = 1.0 / 3.0  # lattice speed of sound squared
DEM_BLOWUP = 1.0  # DEM energy error (in units of the initial kinetic energy) that marks blow-up


def _timed_steps(step, n):
    """Run the first step untimed (JIT warm-up), time the rest."""
    step(1)
    t0 = time.perf_counter()
    if n > 1:
        step(n - 1)
    return time.perf_counter() - t0


def drag(s: dict) -> dict:
    """Zick & Homsy periodic-array drag at one (cells per diameter, weighting, phi method, precision)."""
    c = float(s["concentration"])
    ratio = (6 * c / math.pi) ** (1 / 3)  # d / L
    L = max(4, round(float(s["cells_per_diameter"]) / ratio))
    a = 0.5 * L * ratio
    tau, g = float(s["tau"]), 1e-6
    nu = (tau - 0.5) / 3
    fl = Fluid((L, L, L), collision=s["collision"], tau=tau, precision=s["precision"],
               body_force=(0, 0, g), weighting=s["weighting"])
    sl = map_solid((L, L, L), (True,) * 3, np.array([[L / 2] * 3]), [a], method=s["solid_fraction"])
    ex = np.zeros((sl.n_slots, 3))
    solid = (sl.index, sl.phi, sl.u_s, ex)
    n = int(float(s["viscous_times"]) * L * L / nu)
    wall = _timed_steps(lambda k: fl.step(k, solid=solid), n)
    _, u = fl.moments()
    U = float((u[2].astype(np.float64) * (1 - sl.dense_phi())).mean())
    K = g * L**3 / (6 * math.pi * nu * a * U)
    ref = ZICK_HOMSY_SC[c]
    return {"error": abs(K / ref - 1), "error_signed": K / ref - 1, "value": K, "reference": ref,
            "wall_s": wall, "cell_updates": n * L**3, "cells_per_diameter_actual": 2 * a, "box_cells": L}


def poiseuille(s: dict) -> dict:
    """Body-force Poiseuille channel of H cells: relative L2 error of the steady profile."""
    H, tau = int(s["resolution"]), float(s["tau"])
    nu = (tau - 0.5) / 3
    u_max = 0.02 * 8 / H  # diffusive scaling: Ma falls as 1/H
    F = 8 * nu * u_max / H**2
    fl = Fluid((1, 1, H), stencil=s["stencil"], collision=s["collision"], tau=tau,
               precision=s["precision"], faces=WALLS_Z, body_force=(F, 0, 0))
    y = np.arange(H) + 0.5
    exact = F / (2 * nu) * y * (H - y)
    tol = 1e-10 if s["precision"] == "float64" else 1e-5
    chunk, max_steps = 200, int(30 * H * H / nu)
    state = {"n": 0}

    def run(_):
        u_old = fl.velocity()
        while state["n"] < max_steps:
            fl.step(chunk)
            state["n"] += chunk
            u = fl.velocity()
            if np.max(np.abs(u - u_old)) <= tol * np.max(np.abs(u)):
                return
            u_old = u

    fl.step(1)
    t0 = time.perf_counter()
    run(None)
    wall = time.perf_counter() - t0
    ux = fl.velocity()[0, 0, 0, :].astype(np.float64)
    err = float(np.sqrt(np.mean((ux - exact) ** 2) / np.mean(exact**2)))
    return {"error": err, "wall_s": wall, "cell_updates": (state["n"] + 1) * H, "steps": state["n"] + 1}


from solver.dem.pack import periodic_packing  # noqa: E402


def permeability(s: dict) -> dict:
    """Darcy permeability of a periodic random packing (porosity 0.40) against Kozeny-Carman,
    k = eps^3 d^2 / (180 (1 - eps)^2) (Carman 1937; the constant fits random packings within ~20%,
    so this error includes the correlation's own spread). k = nu U / g, U superficial."""
    x, L = periodic_packing(int(s["spheres"]), 1.0 - float(s["porosity"]), int(s["seed"]))
    n = int(round(L * float(s["cells_per_diameter"])))
    sc = n / L
    r = np.full(len(x), 0.5 * sc)
    sl = map_solid((n,) * 3, (True,) * 3, x * sc, r, method=s["solid_fraction"])
    eps = 1.0 - map_solid((n,) * 3, (True,) * 3, x * sc, r, method="overlap").phi.sum() / n**3
    tau, g = float(s["tau"]), 1e-6
    nu = (tau - 0.5) / 3.0
    fl = Fluid((n,) * 3, collision=s["collision"], tau=tau, precision=s["precision"],
               body_force=(0.0, 0.0, g), weighting=s["weighting"])
    solid = (sl.index, sl.phi, sl.u_s)
    steps = int(s["steps"])
    wall = _timed_steps(lambda k: fl.step(k, solid=solid), steps)
    _, u = fl.moments()
    k = nu * float(((1.0 - sl.dense_phi()) * u[2].astype(np.float64)).mean()) / g / sc**2  # units of d^2
    k_kc = eps**3 / (180.0 * (1.0 - eps) ** 2)
    return {"error": abs(k / k_kc - 1), "error_signed": k / k_kc - 1, "value": k, "reference": k_kc,
            "porosity_measured": eps, "wall_s": wall, "cell_updates": steps * n**3, "box_cells": n}


R_P, RHO_P, KN = 0.005, 2700.0, 1e4
MASS_P = RHO_P * 4 / 3 * math.pi * R_P**3


def restitution(s: dict) -> dict:
    """Head-on particle-wall impact at dt = t_c / N: |e_measured / e - 1|."""
    e, N = float(s["restitution"]), float(s["steps_per_contact"])
    law = ContactLaw(kn=KN, restitution=e, friction=0.5)
    dt = law.contact_time(MASS_P) / N
    speed = 0.5
    p = Particles(position=[[0.05, 0.05, R_P + 7.37 * speed * dt]], radius=R_P, density=RHO_P,
                  velocity=[[0, 0, -speed]])
    dem = DEM(p, Box(lo=[0, 0, 0], hi=[0.1, 0.1, 0.1]), law, law, gravity=(0, 0, 0), dt=dt,
              min_steps_per_contact=1.0)  # the sweep goes below the DEM's own 20-step guard
    dem.step(1)
    steps, t0 = 1, time.perf_counter()
    while not (dem.velocity[0, 2] > 0 and dem.position[0, 2] > R_P) and steps < 100 * N + 100:
        dem.step(1)
        steps += 1
    wall = time.perf_counter() - t0
    e_meas = dem.velocity[0, 2] / speed
    return {"error": abs(e_meas / e - 1), "value": e_meas, "reference": e, "wall_s": wall,
            "cell_updates": steps, "steps": steps}


def tgv_stability(s: dict) -> dict:
    """3-D Taylor-Green vortex at (collision, tau, lattice velocity): unstable or not, energy ratio."""
    N, U, tau = int(s["size"]), float(s["velocity"]), 0.5 + float(s["tau_minus_half"])
    k = 2 * math.pi / N
    x = np.arange(N) + 0.5
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    ux = U * np.sin(k * X) * np.cos(k * Y) * np.cos(k * Z)
    uy = -U * np.cos(k * X) * np.sin(k * Y) * np.cos(k * Z)
    p = U**2 / 16 * (np.cos(2 * k * X) + np.cos(2 * k * Y)) * (np.cos(2 * k * Z) + 2)
    fl = Fluid((N, N, N), stencil=s.get("stencil", "D3Q19"), collision=s["collision"], tau=tau,
               precision=s.get("precision", "float64"))
    fl.set_equilibrium(1 + 3 * p, np.stack([ux, uy, 0 * ux]))
    e0 = float(np.sum(ux**2 + uy**2))
    steps, chunk, n, ratio, unstable, reason = int(s["steps"]), 100, 0, 1.0, False, ""
    fl.step(1)
    n = 1
    t0 = time.perf_counter()
    while n < steps:
        m = min(chunk, steps - n)
        fl.step(m)
        n += m
        u = fl.velocity()
        energy = float(np.sum(u.astype(np.float64) ** 2))
        umax = float(np.max(np.abs(u))) if np.all(np.isfinite(u)) else math.inf
        ratio = energy / e0 if math.isfinite(energy) else math.inf
        if not math.isfinite(umax):
            unstable, reason = True, "NaN/Inf"
        elif umax > 2 * U:
            unstable, reason = True, "peak velocity doubled"
        elif ratio > ENERGY_GROWTH:
            unstable, reason = True, "kinetic energy grew"
        if unstable:
            break
    wall = time.perf_counter() - t0
    return {"error": ratio if math.isfinite(ratio) else 1e30, "energy_ratio": min(ratio, 1e30),
            "unstable": unstable, "reason": reason, "steps_run": n, "wall_s": wall,
            "cell_updates": n * N**3}


def dem_energy(s: dict) -> dict:
    """Elastic gas of 27 spheres under gravity at dt = t_c / N: energy error and blow-up."""
    N, T = float(s["steps_per_contact"]), float(s["contact_times"])
    rng = np.random.default_rng(7)
    law = ContactLaw(kn=KN, cn=0.0, friction=0.0)
    grid_ = np.stack(np.meshgrid(*[np.arange(3)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = 0.012 + 0.014 * grid_ + rng.uniform(-0.001, 0.001, (27, 3))
    p = Particles(position=x, radius=R_P, density=RHO_P, velocity=rng.normal(0, 0.3, (27, 3)))
    tc = law.contact_time(MASS_P / 2)
    dem = DEM(p, Box(lo=[0, 0, 0], hi=[0.052, 0.052, 0.052]), law, law, gravity=(0, 0, -9.81), dt=tc / N,
              min_steps_per_contact=1.0)
    energy = lambda: dem.kinetic_energy() + dem.potential_energy() + dem.elastic_energy()  # noqa: E731
    e0, ke0 = energy(), dem.kinetic_energy()
    steps = max(1, int(T * N))
    chunk = max(1, steps // 200)
    err, n, reason = 0.0, 0, ""
    t0 = time.perf_counter()
    try:
        while n < steps:
            m = min(chunk, steps - n)
            dem.step(m)
            n += m
            e = energy()
            err = max(err, abs(e - e0) / ke0) if math.isfinite(e) else math.inf
            if err > DEM_BLOWUP:
                reason = "energy blew up" if math.isfinite(err) else "NaN/Inf"
                break
    except (ValueError, FloatingPointError, RuntimeError) as exc:  # the DEM refusing a broken state
        err, reason = math.inf, f"solver stopped: {exc}"[:120]
    wall = time.perf_counter() - t0
    return {"error": min(err, 1e30), "unstable": err > DEM_BLOWUP, "reason": reason, "wall_s": wall,
            "cell_updates": n * 27, "steps_run": n}


def _channel(drho: float, L: int, H: int, tau: float, collision: str):
    """Steady channel between pressure faces (x) and walls (z): slice means of rho and u_x, steps, wall."""
    faces = {"x-": ("pressure", 1.0 + drho), "x+": ("pressure", 1.0), **WALLS_Z}
    fl = Fluid((L, 1, H), collision=collision, tau=tau, precision="float64", faces=faces)
    x = np.arange(L) + 0.5
    rho0 = np.broadcast_to((1.0 + drho * (1 - x / L))[:, None, None], (L, 1, H)).copy()
    fl.set_equilibrium(rho0, (0.0, 0.0, 0.0))
    fl.step(1)
    n, u_old, t0 = 1, fl.velocity(), time.perf_counter()
    while n < 200 * L * H:
        fl.step(250)
        n += 250
        u = fl.velocity()
        if np.max(np.abs(u - u_old)) <= 1e-11 * np.max(np.abs(u)):
            break
        u_old = u
    wall = time.perf_counter() - t0
    rho, u = fl.moments()
    return rho.mean(axis=(1, 2)), u[0].mean(axis=(1, 2)), n, wall


@functools.lru_cache(maxsize=8)  # the reference run is shared by every point of the grid
def _channel_response(drho: float, L: int, H: int, tau: float, collision: str):
    """(mean Darcy velocity, central pressure gradient) per unit density drop, steps, wall."""
    rho, ux, n, wall = _channel(drho, L, H, tau, collision)
    x, c = np.arange(L) + 0.5, slice(L // 4, 3 * L // 4)
    slope = -np.polyfit(x[c], (rho[c] - 1.0) * CS2, 1)[0]
    return float(ux.mean()) / drho, float(slope) / drho, n, wall


def pressure_channel(s: dict) -> dict:
    """Darcy velocity and pressure gradient error caused by drho/rho between two pressure faces."""
    L, H, tau, coll = int(s["length"]), int(s["height"]), float(s["tau"]), s["collision"]
    q, grad, n, wall = _channel_response(float(s["density_variation"]), L, H, tau, coll)
    q0, grad0, _, _ = _channel_response(float(s["reference_density_variation"]), L, H, tau, coll)
    theory = CS2 / L * H * H / (12 * (tau - 0.5) / 3)  # incompressible mean velocity per unit drho
    return {"error": abs(q / q0 - 1), "error_signed": q / q0 - 1, "gradient_error": abs(grad / grad0 - 1),
            "predicted_error": float(s["density_variation"]) / 2,
            "reference_vs_theory": q0 / theory - 1, "wall_s": wall, "cell_updates": n * L * H, "steps": n}


def _settling_scene(s: dict, dem_steps_per_contact: float) -> dict:
    d, nu, cells, box = float(s["diameter_m"]), float(s["viscosity_m2_s"]), float(s["cells_per_diameter"]), 3
    law = {"kn_n_m": float(s["kn_n_m"]), "kt_n_m": 0.285 * float(s["kn_n_m"]), "restitution": 0.5,
           "friction": 0.3}
    wall = {"kind": "wall"}
    return {"name": "coupled_substeps", "domain": {"size_m": [box * d] * 3, "faces": {
                f: wall for f in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")}},
            "fluid": {"density_kg_m3": 1000.0, "viscosity_m2_s": nu}, "gravity_m_s2": [0.0, 0.0, -9.81],
            "particles": {"spheres": [{"centre_m": [box * d / 2, box * d / 2, float(s["drop_diameters"]) * d],
                                       "diameter_m": d, "density_kg_m3": s["particle_density_kg_m3"]}]},
            "contact": {"particle_particle": law, "particle_wall": dict(law)},
            "numerics": {"cells_per_diameter": cells, "collision": "TRT", "tau": float(s["tau"]),
                         "precision": "float64", "dem_steps_per_contact": dem_steps_per_contact,
                         "limits": {"min_dem_steps_per_contact": 0.01}},  # the sweep goes below the floor
            "run": {"duration_s": float(s["duration_s"]), "output_interval_s": float(s["duration_s"])}}


def _settle(s: dict, substeps: int):
    key = json.dumps({k: v for k, v in s.items() if k != "substeps"}, sort_keys=True)
    return _settle_cached(key, substeps)


@functools.lru_cache(maxsize=8)  # the reference run is shared by every point of the grid
def _settle_cached(key: str, substeps: int):
    """Height of the sphere after every LBM step at ``substeps`` DEM steps per LBM step."""
    from solver.config import Scene, validate

    s = json.loads(key)
    from solver.coupling.run import build
    from solver.units import derive_numerics

    num = derive_numerics(validate(Scene, _settling_scene(s, 20.0)))
    tc = min(num.contact_time_pp_s, num.contact_time_pw_s)
    scene = validate(Scene, _settling_scene(s, (substeps - 0.5) * tc / num.dt_s))  # ceil -> substeps
    num, _, coupled, particles = build(scene)
    assert coupled.dem_substeps == substeps, (coupled.dem_substeps, substeps)
    z, unstable, reason = [], False, ""
    coupled.step()
    t0 = time.perf_counter()
    try:
        for _ in range(num.lbm_steps - 1):
            coupled.step()
            z.append(float(particles.position[0, 2]))
            if not (math.isfinite(z[-1]) and 0 < z[-1] < scene.domain.size_m[2]):
                unstable, reason = True, "sphere left the box"
                break
    except (ValueError, IndexError, FloatingPointError, RuntimeError) as exc:  # a broken state refused
        unstable, reason = True, f"solver stopped: {exc}"[:120]
    wall = time.perf_counter() - t0
    return np.array(z), unstable, reason, wall, num


def coupled_substeps(s: dict) -> dict:
    """Settling sphere hitting the floor: trajectory error at n DEM substeps per LBM step."""
    z, unstable, reason, wall, num = _settle(s, int(s["substeps"]))
    z_ref, *_ = _settle(s, int(s["reference_substeps"]))
    d = float(s["diameter_m"])
    err = math.inf if unstable else float(np.max(np.abs(z - z_ref[: len(z)]))) / d
    return {"error": min(err, 1e30), "unstable": unstable, "reason": reason, "wall_s": wall,
            "cell_updates": len(z) * int(np.prod(num.grid_shape)), "dem_substeps": int(s["substeps"]),
            "dem_steps_per_contact": num.dem_steps_per_contact, "rest_height_over_d": z_ref[-1] / d}


CASES = {"drag": drag, "permeability": permeability, "poiseuille": poiseuille, "restitution": restitution,
         "stability_lbm": tgv_stability, "stability_dem": dem_energy, "pressure_channel": pressure_channel,
         "coupled_substeps": coupled_substeps}
# which grid entries are swept (lists) and which are fixed, per case
_SWEPT = {
    "drag": ["cells_per_diameter", "weighting", "solid_fraction", "precision"],
    "permeability": ["cells_per_diameter", "weighting"],
    "poiseuille": ["resolution", "stencil", "collision", "precision"],
    "restitution": ["steps_per_contact"],
    "stability_lbm": ["collision", "tau_minus_half", "velocity"],
    "stability_dem": ["steps_per_contact"],
    "pressure_channel": ["density_variation"],
    "coupled_substeps": ["substeps"],
}


def run_case(name: str, settings: dict) -> dict:
    """One real solver run of case ``name`` at ``settings``."""
    if name not in CASES:
        raise ValueError(f"case={name!r} unknown; use one of {sorted(CASES)}")
    return CASES[name](settings)


def grid(name: str, cfg) -> list[dict]:
    """Every settings point of case ``name`` in an AccuracyConfig (cartesian product of the lists)."""
    g = getattr(cfg, name).model_dump()
    swept = _SWEPT[name]
    fixed = {k: v for k, v in g.items() if k not in swept}
    combos = itertools.product(*(g[k] for k in swept))
    return [dict(fixed, **dict(zip(swept, combo, strict=True))) for combo in combos]


def run_grid(name: str, cfg, log=None) -> list[dict]:
    """Run every point of a case; each record holds the settings (under ``settings``) and the result."""
    out = []
    for s in grid(name, cfg):
        r = run_case(name, s)
        out.append({"case": name, "settings": s, **r})
        if log:
            log(f"{name} {s}: error {r['error']:.4g}, wall {r['wall_s']:.2f} s")
    return out
