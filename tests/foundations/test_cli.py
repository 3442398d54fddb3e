"""The check command: readable table or JSON; a broken scene exits 2 with every message, no traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).parents[2]


def run(*args):
    return subprocess.run([sys.executable, "-m", "solver", *args], capture_output=True, text=True, cwd=ROOT)


def test_check_prints_table():
    r = run("check", "config/scenes/seepage_column.yaml")
    assert r.returncode == 0, r.stderr
    assert "relaxation time tau" in r.stdout and "viscosity scale factor" in r.stdout


def test_check_json():
    r = run("check", "--json", "config/scenes/fixed_sphere_periodic.yaml")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["numerics"]["tau"] == 0.8 and out["scene"]["name"] == "fixed_sphere_periodic"


def test_broken_scene_exits_2_without_traceback(tmp_path):
    d = yaml.safe_load((ROOT / "config/scenes/seepage_column.yaml").read_text())
    d["numerics"]["viscosity_scaling"] = "none"
    d["numerics"]["dem_steps_per_contact"] = 5
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(d))
    r = run("check", str(bad))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert "tau_min" in r.stderr and "dem_steps_per_contact" in r.stderr


def test_missing_and_unparsable_files(tmp_path):
    r = run("check", str(tmp_path / "nope.yaml"))
    assert r.returncode == 2 and "cannot read" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "x.yaml"
    bad.write_text("a: [1, 2\n")
    r = run("check", str(bad))
    assert r.returncode == 2 and "not valid YAML" in r.stderr
    # a binary file, e.g. a run's netCDF given where its scene was meant (was: a UnicodeDecodeError)
    nc = tmp_path / "run.nc"
    nc.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)))
    outs = ["--out", str(tmp_path / "o.nc")]
    for cmd in (["check"], ["run", *outs], ["pack", *outs]):
        r = run(cmd[0], str(nc), *cmd[1:])
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "not a text file (a netCDF file" in r.stderr


def test_check_refuses_a_sphere_outside_the_box_as_run_does(tmp_path):
    """A sphere poking through a wall is refused by `check` itself (before: only `run` refused it)."""
    d = yaml.safe_load((ROOT / "config/scenes/settling_sphere.yaml").read_text())
    d["particles"]["spheres"][0]["centre_m"][2] = 0.159  # radius 7.5 mm, box 0.16 m tall
    bad = tmp_path / "out.yaml"
    bad.write_text(yaml.safe_dump(d))
    r = run("check", str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "reach above 0.16 m on axis z" in r.stderr and "#0" in r.stderr


def test_tau_max_fix_names_a_change_that_helps(tmp_path):
    """Above tau_max with TRT already chosen, the fix must not be 'use TRT'."""
    d = yaml.safe_load((ROOT / "config/scenes/settling_sphere.yaml").read_text())
    d["numerics"]["tau"] = 5.0
    bad = tmp_path / "tau.yaml"
    bad.write_text(yaml.safe_dump(d))
    r = run("check", str(bad))
    line = next(t for t in r.stderr.splitlines() if "tau_max" in t)
    assert r.returncode == 2 and "collision: TRT" not in line and "dt <=" in line


def test_check_takes_a_sweep_config_and_prints_the_numerics_every_run_shares():
    """`check` on a sweep config (config/config.yaml) validates it as the Snakefile does and prints the
    numerics of the largest gradient's seep scene, not a scene's 'unknown key' for every sweep key."""
    r = run("check", "config/config.yaml")
    assert r.returncode == 0, r.stderr
    assert "sweep 'sand_boiling'" in r.stdout and "largest gradient i = 1.25" in r.stdout
    assert "relaxation time tau" in r.stdout and "LBM time step dt" in r.stdout
    assert "unknown key" not in r.stdout + r.stderr


def test_check_sweep_json_estimates_the_bed_before_the_pack():
    """--json on a sweep: the resolved sweep, the scene of its largest gradient and its numerics. The bed
    height is the grains' volume at porosity 0.4 over the box floor (computed here from the YAML), and
    the scene's lower pressure face carries the largest gradient's head over that bed."""
    import math

    r = run("check", "--json", "config/tiny.yaml")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    cfg = yaml.safe_load((ROOT / "config/tiny.yaml").read_text())
    pk = cfg["packing"]
    h = pk["n_particles"] * math.pi / 6 * pk["diameter_m"] ** 3 / (0.6 * pk["box_m"][0] * pk["box_m"][1])
    assert out["estimated_bed_height_m"] == pytest.approx(h, rel=1e-12)
    assert out["sweep"]["gradients"] == cfg["gradients"]
    i_max = max(cfg["gradients"] + ([cfg["ramp"]["gradient_to"]] if cfg.get("ramp") else []))
    assert out["scene"]["domain"]["faces"]["z_min"]["head_m"] == pytest.approx(i_max * h, rel=1e-12)
    assert out["numerics"]["tau"] == pytest.approx(cfg["column"]["numerics"]["tau_target"], rel=1e-9)


def test_broken_sweep_config_names_the_field_and_the_fix(tmp_path):
    """A sweep whose tau_target is below the limit: exit 2, the field and the fix, no traceback."""
    d = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    d["column"]["numerics"]["tau_target"] = 0.505
    bad = tmp_path / "sweep.yaml"
    bad.write_text(yaml.safe_dump(d))
    r = run("check", str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "unknown key" not in r.stderr
    assert "tau_min = 0.51" in r.stderr and "raise numerics.tau_target (now 0.505) to >= 0.51" in r.stderr


def test_run_refuses_a_sweep_config_and_says_how_to_run_it():
    """`run` given a sweep config: exit 2 and the commands that run the sweep or one of its runs."""
    r = run("run", "config/config.yaml", "--out", "never_written.nc")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "unknown key" not in r.stderr
    assert "is a sweep config" in r.stderr and "snakemake -j2 --configfile config/config.yaml" in r.stderr
    assert not (ROOT / "never_written.nc").exists()


def test_pack_of_a_sweep_config_is_the_pipelines_pack(tmp_path):
    """`pack` given a sweep config packs its `packing:` -- bit for bit the bed the Snakefile's pack rule
    makes from the resolved packing file (config/tiny.yaml: 36 grains, about a second)."""
    import numpy as np
    import xarray as xr

    from solver.sweep import load_sweep, resolved_parts

    cfg = load_sweep(yaml.safe_load((ROOT / "config/tiny.yaml").read_text()))
    part = tmp_path / "packing.yaml"
    part.write_text(yaml.safe_dump(resolved_parts(cfg)["packing"]))
    for src, out in (("config/tiny.yaml", "a.nc"), (str(part), "b.nc")):
        r = run("pack", src, "--out", str(tmp_path / out), "--threads", "1")
        assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "a.nc") as a, xr.open_dataset(tmp_path / "b.nc") as b:
        assert set(a.data_vars) == set(b.data_vars) and "position" in a
        for v in a.data_vars:
            np.testing.assert_array_equal(a[v].values, b[v].values)


def test_check_and_run_on_a_packing_config(tmp_path):
    """A packing config (a top-level `pack:`, as the pipeline writes it) is checked as one by `check` and
    refused by `run` with the `pack` command that uses it, not a scene's missing-field list."""
    from solver.sweep import load_sweep, resolved_parts

    cfg = load_sweep(yaml.safe_load((ROOT / "config/tiny.yaml").read_text()))
    part = tmp_path / "packing.yaml"
    part.write_text(yaml.safe_dump(resolved_parts(cfg)["packing"]))
    r = run("check", str(part))
    assert r.returncode == 0, r.stderr
    assert "packing config" in r.stdout and f"{cfg.packing.n_particles} spheres" in r.stdout
    r = run("run", str(part), "--out", str(tmp_path / "x.nc"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "required field" not in r.stderr
    assert "is a packing config" in r.stderr and "python -m solver pack" in r.stderr


def test_a_packing_file_that_is_not_a_packing_is_named(tmp_path):
    """particles.packing_file naming a YAML, a netCDF without the packing's variables, or a run file (a
    time series): `check` exits 2 with what the file is and nothing else (it was xarray's backend list
    in a traceback; a run file passed as a packing)."""
    import numpy as np
    import xarray as xr

    d = yaml.safe_load((ROOT / "config/scenes/settling_sphere.yaml").read_text())
    d["particles"] = {"packing_file": str(ROOT / "config/tiny.yaml")}
    d["numerics"].pop("dx_m", None)
    d["numerics"]["cells_per_diameter"] = 8
    other = tmp_path / "other.nc"
    xr.Dataset({"x": ("n", np.arange(3.0))}).to_netcdf(other)
    run_like = tmp_path / "run.nc"
    xr.Dataset({"position": (("time", "particle", "axis"), np.zeros((2, 1, 3))),
                "radius": ("particle", [0.005]),
                "particle_density": ("particle", [2650.0])}).to_netcdf(run_like)
    for path, what in ((ROOT / "config/tiny.yaml", "not a netCDF packing"), (other, "lacks ['position'"),
                       (run_like, "is a run file (a time series), not a packing")):
        d["particles"] = {"packing_file": str(path)}
        f = tmp_path / "scene.yaml"
        f.write_text(yaml.safe_dump(d))
        r = run("check", str(f))
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert what in r.stderr and "no particles to take a diameter" not in r.stderr, r.stderr


def test_more_threads_than_numba_has_is_said(tmp_path):
    """`--threads` above NUMBA_NUM_THREADS runs on those it has and says so (it was silent)."""
    import numba

    most = numba.config.NUMBA_NUM_THREADS
    r = run("pack", "config/tiny.yaml", "--out", str(tmp_path / "p.nc"), "--threads", str(most + 7))
    assert r.returncode == 0, r.stderr
    assert f"--threads {most + 7} is more than the {most} threads Numba has here" in r.stderr
