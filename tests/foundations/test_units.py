"""Units: reversible conversions, and each refusal rule triggered by one specific bad scene."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from solver.config import ConfigError, Scene, validate
from solver.limits import LIMITS
from solver.units import (
    DIMENSIONS,
    Units,
    contact_time,
    damping_from_restitution,
    derive_numerics,
    terminal_velocity,
)

ROOT = Path(__file__).parents[2]


def scene(name: str, **edits) -> dict:
    d = yaml.safe_load((ROOT / "config/scenes" / f"{name}.yaml").read_text())
    for dotted, value in edits.items():
        keys = dotted.split("__")
        t = d
        for k in keys[:-1]:
            t = t[k]
        t[keys[-1]] = value
    return d


def refusal(d: dict) -> str:
    with pytest.raises(ConfigError) as e:
        derive_numerics(validate(Scene, d))
    return str(e.value)


@given(
    dx=st.floats(1e-5, 1e-1), dt=st.floats(1e-7, 1e-1), rho=st.floats(1.0, 2e4),
    value=st.floats(-1e6, 1e6, allow_nan=False), kind=st.sampled_from(sorted(DIMENSIONS)),
)
def test_conversions_are_reversible(dx, dt, rho, value, kind):
    u = Units(dx, dt, rho)
    back = u.to_physical(u.to_lattice(value, kind), kind)
    assert back == pytest.approx(value, rel=1e-12, abs=1e-300)


def test_pressure_density_relation_is_eq_11():
    """p = c_s^2 rho with c_s^2 = 1/3 (dx/dt)^2: 1 Pa at dx=1 mm, dt=0.1 ms, rho=1000."""
    u = Units(1e-3, 1e-4, 1000.0)
    drho = u.lattice_density(1.0) - 1.0
    assert drho == pytest.approx(3 * 1.0 * (1e-4) ** 2 / (1000.0 * (1e-3) ** 2), rel=1e-12)
    assert u.excess_pressure_pa(1.0 + drho) == pytest.approx(1.0, rel=1e-12)


def test_units_derive_damping_with_the_dem_contact_law():
    """The dashpot reported by check is the one that gives the target restitution under the DEM's
    no-tension rule (Schwager & Poeschel 2007), and the contact time is pi sqrt(m/k) undamped."""
    from solver.dem.contact_law import collision_no_tension

    num = derive_numerics(validate(Scene, scene("seepage_column")))
    m = 2700 * math.pi / 6 * 0.01**3
    e, _, _ = collision_no_tension(1e4, num.damping_pp_n_s_m, m / 2)
    assert e == pytest.approx(0.3, rel=1e-9)
    assert contact_time(1e4, 0.0, m) == pytest.approx(math.pi * math.sqrt(m / 1e4), rel=1e-14)
    assert damping_from_restitution(1.0, 1e4, m) == 0.0


def test_restitution_below_no_tension_minimum_refused():
    d = scene("seepage_column")
    d["contact"]["particle_particle"]["restitution"] = 0.1
    msg = refusal(d)
    assert "contact.particle_particle.restitution = 0.1" in msg


def test_terminal_velocity_stokes_limit():
    """At Re << 1 Schiller-Naumann reduces to Stokes: v = (rho_p - rho_f) g d^2 / (18 mu)."""
    d, rp, rf, nu, g = 1e-4, 2700.0, 1000.0, 1e-3, 9.81
    stokes = (rp - rf) * g * d**2 / (18 * rf * nu)
    assert terminal_velocity(d, rp, rf, nu, g) == pytest.approx(stokes, rel=2e-3)


# ------------------------------------------------------------------------------------------- refusals
def test_refuses_tau_too_close_to_half_with_fix():
    msg = refusal(scene("seepage_column", numerics__viscosity_scaling="none"))
    assert "tau = 0.50" in msg and "tau_min = 0.51" in msg
    assert "raise fluid.viscosity_m2_s to >=" in msg and "m^2/s" in msg and "dx <=" in msg


def test_refuses_lattice_velocity_with_fix():
    msg = refusal(scene("settling_sphere", numerics__tau=None, numerics__dt_s=0.01))
    assert "largest lattice velocity" in msg and "max_lattice_velocity = 0.1" in msg
    assert "lower numerics.dt_s to <=" in msg


def test_refuses_density_variation_with_fix():
    d = scene("seepage_column", numerics__dt_s=1e-3)
    msg = refusal(d)
    assert "drho/rho" in msg and "max_density_variation = 0.02" in msg and "dt <=" in msg


def test_refuses_dem_step_above_contact_fraction():
    msg = refusal(scene("seepage_column", numerics__dem_steps_per_contact=10))
    assert "numerics.dem_steps_per_contact = 10" in msg and "raise it to >= 20" in msg


def test_refuses_too_few_cells_per_diameter():
    msg = refusal(scene("seepage_column", numerics__cells_per_diameter=4))
    assert "4 cells per smallest diameter" in msg
    assert f"numerics.cells_per_diameter >= {LIMITS.min_cells_per_diameter:g}" in msg  # the one table


def test_refuses_non_whole_number_of_cells():
    msg = refusal(scene("seepage_column", domain__size_m=[0.0403, 0.04, 0.1]))
    assert "domain.size_m[x] = 0.0403 m is not a whole number of cells" in msg


def test_refuses_tau_above_bgk_range():
    msg = refusal(scene("fixed_sphere_periodic", numerics__collision="BGK", numerics__tau=1.5))
    assert "tau = 1.5 is above tau_max = 1" in msg and "use numerics.collision: TRT" in msg


def test_all_violations_at_once():
    d = scene("seepage_column", numerics__viscosity_scaling="none", numerics__dem_steps_per_contact=10,
              numerics__cells_per_diameter=4)
    msg = refusal(d)
    assert msg.count("\n- ") >= 2 and "tau_min" in msg and "dem_steps_per_contact" in msg


def test_viscosity_scaling_is_reported_and_reaches_target_tau():
    num = derive_numerics(validate(Scene, scene("seepage_column")))
    assert num.tau == pytest.approx(0.6, rel=1e-12)
    assert num.viscosity_scale_factor == pytest.approx(
        num.fluid_viscosity_simulated_m2_s / num.fluid_viscosity_physical_m2_s)
    assert num.viscosity_scale_factor > 1
    assert num.density_variation <= 0.02 * (1 + 1e-9)
    # the DEM step divides the LBM step and resolves the contact
    assert num.dem_dt_s * num.dem_substeps == pytest.approx(num.dt_s, rel=1e-12)
    assert num.dem_steps_per_contact >= 20


def test_lattice_body_force_conversion():
    num = derive_numerics(validate(Scene, scene("fixed_sphere_periodic")))
    a_lat = np.array(num.lattice_body_force)
    assert a_lat[2] == pytest.approx(1e-2 * num.dt_s**2 / num.dx_m, rel=1e-12)
