"""Every limit of the one table (solver/limits.py, values from solver/limits_measured.json) refuses a
scene just beyond it and passes one just inside (issue 7 item 2), through ``python -m solver check``:
exit 2 and a message naming the field, the value, the limit and a fix. Parametrised over the table, so
a table the workflow regenerates is tested with its own values."""

from __future__ import annotations

import json
from dataclasses import fields
from functools import partial

import pytest
import yaml

from solver.cli import main
from solver.limits import LIMITS, LimitTable, load_limits

DX = 1.25e-3  # 10 cells across the 12.5 mm cube
LAW = {"kn_n_m": 1.0e4, "kt_n_m": 2.86e3, "restitution": 0.5, "friction": 0.5}
PERIODIC = {"kind": "periodic"}
BEYOND, INSIDE = 0.95, 1.05  # the value as a fraction of its distance to the limit (see builders)


def sphere_cube(numerics=None, d=0.01, fixed=True):
    """One sphere in a periodic cube driven by a body force (fixed_sphere_periodic, TRT, tau 0.8)."""
    num = {"dx_m": DX, "collision": "TRT", "tau": 0.8, "precision": "float64"}
    num.update(numerics or {})
    return {
        "name": "limit_probe",
        "domain": {"size_m": [10 * DX] * 3, "faces": {f: PERIODIC for f in
                   ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")}},
        "fluid": {"density_kg_m3": 1000.0, "viscosity_m2_s": 1.0e-3, "body_acceleration_m_s2": [0, 0, 1e-2]},
        "gravity_m_s2": [0.0, 0.0, 0.0],
        "particles": {"spheres": [{"centre_m": [5 * DX] * 3, "diameter_m": d, "density_kg_m3": 2700.0,
                                   "fixed": fixed}]},
        "contact": {"particle_particle": dict(LAW), "particle_wall": dict(LAW)},
        "numerics": num,
        "run": {"duration_s": 0.5, "output_interval_s": 0.05},
    }


def pressure_channel(drop_pa):
    """Fluid only: 64 x 1 x 8 mm channel, pressure faces on x, walls on z; dt = 1 ms, tau 0.8, so that
    drho/rho = 3 dp dt^2 / (rho dx^2) = 3 dp / 1000 and the peak lattice velocity is 1.25e-3 dp."""
    wall = {"kind": "wall"}
    return {
        "name": "limit_probe_channel",
        "domain": {"size_m": [0.064, 0.001, 0.008], "faces": {
            "x_min": {"kind": "pressure", "pressure_pa": drop_pa},
            "x_max": {"kind": "pressure", "pressure_pa": 0.0},
            "y_min": PERIODIC, "y_max": PERIODIC, "z_min": wall, "z_max": wall}},
        "fluid": {"density_kg_m3": 1000.0, "viscosity_m2_s": 1.0e-4},
        "gravity_m_s2": [0.0, 0.0, 0.0],
        "particles": {"spheres": []},
        "contact": {"particle_particle": dict(LAW), "particle_wall": dict(LAW)},
        "numerics": {"dx_m": 1e-3, "dt_s": 1e-3, "collision": "TRT"},
        "run": {"duration_s": 0.5, "output_interval_s": 0.05},
    }


def _tau(collision, side, limit, f):
    """side -1: tau_min (below it for f < 1); +1: tau_max (above it for f < 1)."""
    tau = 0.5 + (limit - 0.5) * (f if side < 0 else 2 - f)  # the distance to 1/2 scaled
    shown = f"tau = {tau:.6g}" if side < 0 else f"tau = {tau:.4g}"
    return sphere_cube({"collision": collision, "tau": tau}), shown


def _lattice_velocity(limit, f):
    dt = 0.3 * DX**2 / (3 * 1e-3)  # tau 0.8 at nu = 1e-3
    u = (2 - f) * limit * DX / dt  # 2 - f: beyond the limit when f < 1
    return sphere_cube({"velocity_scale_m_s": u}), f"largest lattice velocity {(2 - f) * limit:.3g}"


def _density(limit, f):
    drho = (2 - f) * limit
    return pressure_channel(drho * 1000.0 / 3.0), f"drho/rho = {drho:.3g}"


def _dem(limit, f):
    n = f * limit
    return sphere_cube({"dem_steps_per_contact": n}, fixed=False), f"numerics.dem_steps_per_contact = {n:g}"


def _cells(limit, f):
    d = f * limit * DX
    return sphere_cube(d=d), f"gives {f * limit:.3g} cells per smallest diameter"


# limit name -> (scene builder(limit, f), what the refusal must name besides the value, the fix)
PROBES = {
    "tau_min_bgk": (partial(_tau, "BGK", -1), "tau_min = {lim:g} for BGK", "raise fluid.viscosity_m2_s"),
    "tau_min_trt": (partial(_tau, "TRT", -1), "tau_min = {lim:g} for TRT", "raise fluid.viscosity_m2_s"),
    "tau_max_bgk": (partial(_tau, "BGK", 1), "tau_max = {lim:g} for BGK", "use numerics.collision: TRT"),
    "tau_max_trt": (partial(_tau, "TRT", 1), "tau_max = {lim:g} for TRT", "lower numerics.dt_s/tau"),
    "max_lattice_velocity": (_lattice_velocity, "max_lattice_velocity = {lim:g}", "lower numerics.dt_s"),
    "max_density_variation": (_density, "max_density_variation = {lim:g}", "lower the time step to dt <="),
    "min_dem_steps_per_contact": (_dem, "safe minimum {lim:g} steps", "raise it to >= {lim:g}"),
    "min_cells_per_diameter": (_cells, "below the minimum {lim:g}", "numerics.cells_per_diameter >= {lim:g}"),
}


def _check(tmp_path, scene, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene))
    rc = main(["check", str(path)])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_every_limit_of_the_table_has_a_probe():
    assert set(PROBES) == {f.name for f in fields(LimitTable)}


@pytest.mark.parametrize("name", sorted(PROBES))
def test_scene_beyond_limit_is_refused_inside_passes(name, tmp_path, capsys):
    limit = getattr(LIMITS, name)
    build, names_limit, fix = PROBES[name]
    scene, value = build(limit, BEYOND)
    rc, _, err = _check(tmp_path, scene, capsys)
    assert rc == 2, err
    assert "Traceback" not in err and err.count("\n- ") == 1, err  # this limit only, no other
    for part in (value, names_limit.format(lim=limit), fix.format(lim=limit)):
        assert part in err, (part, err)
    scene, _ = build(limit, INSIDE)
    rc, out, err = _check(tmp_path, scene, capsys)
    assert rc == 0 and ": OK" in out, err


def test_committed_table_is_the_measured_one():
    """solver/limits_measured.json is what the units module uses, and states each value's source."""
    table, sources = load_limits()
    assert table == LIMITS
    measured = {k for k, s in sources.items() if s.startswith("measured")}
    assert {"tau_min_bgk", "tau_min_trt", "min_dem_steps_per_contact", "min_cells_per_diameter",
            "max_density_variation"} <= measured


def test_broken_table_is_a_clear_error(tmp_path):
    bad = tmp_path / "limits.json"
    bad.write_text(json.dumps({"limits": {"tau_min_bgk": {"value": -1}}}))
    with pytest.raises(ValueError, match=r"limits.tau_min_bgk .*finite positive.*snakemake -j2 accuracy"):
        load_limits(bad)
