"""The sweep config: validated at parse time, dry runs plan, the seep scene carries the gradient."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml

from solver.config import ConfigError
from solver.io.netcdf import write_netcdf_atomic
from solver.sweep import gradient_id, load_sweep, ramp_scene, seep_scene
from solver.units import derive_numerics

ROOT = Path(__file__).parents[2]


def default_cfg() -> dict:
    return yaml.safe_load((ROOT / "config/config.yaml").read_text())


def fake_packing(path: Path, n: int = 150, bed: float = 0.052) -> Path:
    rng = np.random.default_rng(0)
    ds = xr.Dataset(
        {
            "position": (("particle", "axis"), rng.uniform(0.005, 0.045, (n, 3)),
                         {"units": "m", "long_name": "particle centre"}),
            "radius": ("particle", np.full(n, 0.005), {"units": "m", "long_name": "radius"}),
            "particle_density": ("particle", np.full(n, 2700.0),
                                 {"units": "kg m-3", "long_name": "particle density"}),
        },
        coords={"axis": ("axis", ["x", "y", "z"], {"long_name": "Cartesian axis"})},
        attrs={"bed_height_m": bed, "porosity_bulk": 0.41},
    )
    return write_netcdf_atomic(ds, path)


@pytest.mark.parametrize("name", ["config.yaml", "paper.yaml", "tiny.yaml"])
def test_dry_run_plans(name, tmp_path):
    cfg = yaml.safe_load((ROOT / "config" / name).read_text())
    cfg["output_dir"] = str(tmp_path / "results")
    cfgfile = tmp_path / name
    cfgfile.write_text(yaml.safe_dump(cfg))
    r = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "--configfile", str(cfgfile), "-d", str(ROOT)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    n = len(cfg["gradients"])
    ramp = int("ramp" in cfg)  # the ramp run is one more seep and stress job, and its own analysis
    for rule, count in (("pack", 1), ("seep", n + ramp), ("stress", n + ramp), ("collect", 1), ("plots", 1),
                        ("ramp_scene", ramp), ("ramp", ramp)):
        if count:
            assert any(line.split() == [rule, str(count)] for line in r.stdout.splitlines()), (rule, r.stdout)


def test_invalid_sweep_config_stops_parse_with_clear_error(tmp_path):
    cfg = default_cfg()
    cfg["gradients"] = [0.5, 0.5001]
    cfg["column"]["numerics"]["stencil"] = "D2Q9"
    cfgfile = tmp_path / "bad.yaml"
    cfgfile.write_text(yaml.safe_dump(cfg))
    r = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--configfile", str(cfgfile)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode != 0
    err = r.stdout + r.stderr
    assert "column.numerics.stencil = 'D2Q9'" in err
    assert "Traceback" not in err


def test_an_output_dir_that_is_a_file_stops_parse_with_clear_error(tmp_path):
    """output_dir naming an existing file: the Snakefile says so (it made NotADirectoryError's traceback
    when writing the resolved config into it)."""
    cfg = default_cfg()
    afile = tmp_path / "results"
    afile.write_text("not a folder")
    cfg["output_dir"] = str(afile)
    cfgfile = tmp_path / "bad.yaml"
    cfgfile.write_text(yaml.safe_dump(cfg))
    r = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--configfile", str(cfgfile)],
                       capture_output=True, text=True, cwd=ROOT)
    err = r.stdout + r.stderr
    assert r.returncode != 0 and "Traceback" not in err and "NotADirectoryError" not in err
    assert f"output_dir {afile} is a file, not a folder" in err


@pytest.mark.parametrize("key, value, message", [
    ("cells_per_diameter", 4, "below the minimum 6; set numerics.cells_per_diameter >= 6"),
    ("tau_target", 0.505, "is below tau_min = 0.51 for TRT"),
])
def test_numerics_limits_are_checked_when_the_config_is_read(key, value, message):
    """The units module's limits on the largest gradient's scene refuse the config when it is read
    (the Snakefile's parse), not after the warmup and the pack: no packing file is needed."""
    cfg = default_cfg()
    cfg["column"]["numerics"][key] = value
    with pytest.raises(ConfigError, match="largest gradient") as err:
        load_sweep(cfg, source="config: ")
    assert message in str(err.value)


def test_duplicate_run_ids_refused():
    cfg = default_cfg()
    cfg["gradients"] = [0.95, 0.9501]
    with pytest.raises(ConfigError, match="more than once"):
        load_sweep(cfg)


def test_gradient_ids_are_canonical():
    assert [gradient_id(g) for g in (0, 0.5, 0.987, 1.25)] == ["0.000", "0.500", "0.987", "1.250"]


def test_seep_scene_head_and_shared_time_step(tmp_path):
    """Head difference = i * H_bed; every gradient runs with the step of the largest one."""
    cfg = load_sweep(default_cfg())
    pk = fake_packing(tmp_path / "packing.nc")
    bed = 0.052
    scenes = {g: seep_scene(cfg, g, pk, bed) for g in (0.5, 1.0)}
    for g, sc in scenes.items():
        assert sc.domain.faces.z_min.head_m == pytest.approx(g * bed)
        assert sc.domain.faces.z_max.head_m == 0.0
    dts = {g: derive_numerics(sc).dt_s for g, sc in scenes.items()}
    assert dts[0.5] == dts[1.0]
    num = derive_numerics(scenes[max(cfg.gradients)] if max(cfg.gradients) in scenes
                          else seep_scene(cfg, max(cfg.gradients), pk, bed))
    assert num.density_variation <= 0.02 * (1 + 1e-9)
    lo, hi = scenes[1.0].domain.particle_box()
    assert lo[2] == pytest.approx(2 * num.dx_m) and hi[2] < scenes[1.0].domain.size_m[2]


def test_ramp_scene_rises_from_the_first_to_the_last_gradient_with_the_sweeps_time_step(tmp_path):
    """The ramp run: head i_from * H at t = 0 rising linearly to i_to * H over ramp_s, the run as long as
    the ramp's start + rise + hold, and the same time step as every gradient of the sweep."""
    cfg = default_cfg()
    cfg["ramp"] = {"gradient_from": 0.2, "gradient_to": 1.1, "start_s": 0.1, "ramp_s": 1.5, "hold_s": 0.2}
    sweep = load_sweep(cfg)
    pk = fake_packing(tmp_path / "packing.nc")
    bed = 0.052
    sc = ramp_scene(sweep, pk, bed)
    z = sc.domain.faces.z_min
    assert z.head_m == pytest.approx(0.2 * bed) and z.ramp.to_head_m == pytest.approx(1.1 * bed)
    assert (z.ramp.start_s, z.ramp.end_s) == pytest.approx((0.1, 1.6))
    assert sc.run.duration_s == pytest.approx(1.8)
    assert derive_numerics(sc).dt_s == derive_numerics(seep_scene(sweep, 0.5, pk, bed)).dt_s
    # a ramp beyond the sweep's gradients sets every run's time step (the most demanding drho/rho)
    cfg["ramp"]["gradient_to"] = 2.0
    sweep2 = load_sweep(cfg)
    assert sweep2.largest_gradient() == 2.0
    assert derive_numerics(seep_scene(sweep2, 0.5, pk, bed)).dt_s < derive_numerics(sc).dt_s


def test_a_bed_too_thin_for_the_stress_layers_is_refused_before_packing():
    """Five layers need a bed at least 2.5 grains deep; 3 spheres in the default box make 0.1 grain."""
    cfg = default_cfg()
    cfg["packing"]["n_particles"] = 3
    with pytest.raises(ConfigError) as exc:
        load_sweep(cfg)
    msg = str(exc.value)
    assert "packing.n_particles = 3" in msg and "analysis.layers = 5" in msg and "n_particles >=" in msg
    need = int(msg.split("n_particles >= ")[1].split(",")[0])
    cfg["packing"]["n_particles"] = need          # the suggested fix is accepted
    load_sweep(cfg)


@pytest.mark.parametrize(
    ("ramp", "message"),
    [
        ({"gradient_to": 0.5, "gradient_from": 0.8, "ramp_s": 1.0}, "ramp.gradient_to = 0.5 is not above"),
        ({"gradient_to": 1.1, "ramp_s": 0.01}, "exceeds the ramp run's length"),
        ({"gradient_to": 1.1, "ramp_s": -1.0}, "ramp.ramp_s"),
        ({"gradient_to": 1.1, "ramp_s": 1.0, "rate": 2}, "ramp.rate"),
    ],
)
def test_bad_ramp_sections_are_refused(ramp, message):
    cfg = default_cfg()
    cfg["ramp"] = ramp
    with pytest.raises(ConfigError) as exc:
        load_sweep(cfg)
    assert message in str(exc.value)


def test_sweep_cli_writes_scene(tmp_path):
    cfg = default_cfg()
    col = tmp_path / "column.yaml"
    from solver.sweep import resolved_parts

    col.write_text(yaml.safe_dump(resolved_parts(load_sweep(cfg))["column"]))
    pk = fake_packing(tmp_path / "packing.nc")
    out = tmp_path / "scene.yaml"
    r = subprocess.run([sys.executable, "-m", "solver.sweep", "scene", "--column", str(col), "--gradient",
                        "0.9", "--packing", str(pk), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "solver", "check", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("snakefile", ["Snakefile", "workflow/accuracy.smk"])
def test_lint_reports_only_the_conda_note_the_readme_explains(snakefile):
    """Issue 6 item 6: `snakemake --lint` clean or each remaining lint explained in the README; the
    README explains one ("specify a conda environment or container for each rule")."""
    r = subprocess.run([sys.executable, "-m", "snakemake", "-s", snakefile, "--lint"], cwd=ROOT,
                       capture_output=True, text=True)
    out = r.stdout + r.stderr
    lints = {line.strip() for line in out.splitlines() if line.strip().startswith("* ")}
    assert lints <= {"* Specify a conda environment or container for each rule.:"}, lints
    assert "conda environment or container" in (ROOT / "README.md").read_text()


def test_write_if_changed_keeps_the_mtime_of_an_unchanged_file_and_writes_readable_files(tmp_path):
    """The resolved configs are rewritten only when their text changes (Snakemake's mtime triggers fire
    on real changes only), and with the usual permissions (not mkstemp's 0600)."""
    import os

    from solver.sweep import write_if_changed

    p = write_if_changed(tmp_path / "c" / "column.yaml", "a: 1\n")
    os.utime(p, (1_000_000, 1_000_000))
    write_if_changed(p, "a: 1\n")
    assert p.stat().st_mtime == 1_000_000
    write_if_changed(p, "a: 2\n")
    assert p.read_text() == "a: 2\n" and p.stat().st_mtime > 1_000_000
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask
