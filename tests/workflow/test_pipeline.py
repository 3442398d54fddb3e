"""The tiny sweep end to end with -j2: contract, rerun is a no-op, a killed seep run resumes.

Issue 6 item 7. The tiny config (config/tiny.yaml) is not a physics result (7 grains per layer); the
physics floors are checked on the default sweep (tests/workflow/test_default_sweep.py, slow) and
reported in its plots/report.md, not here.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml

ROOT = Path(__file__).parents[2]


@pytest.fixture
def tiny(tiny_sweep):
    """The session's tiny sweep (tests/workflow/conftest.py), as the dict these tests read."""
    return {"cfg": tiny_sweep.cfg, "cmd": tiny_sweep.cmd, "base": tiny_sweep.base, "out": tiny_sweep.out}


def test_tiny_sweep_produces_the_contract(tiny):
    ds = xr.open_dataset(tiny["out"] / "sweep.nc")
    assert list(ds.gradient.values) == sorted(tiny["cfg"]["gradients"])
    assert ds.effective_stress_zz.dims == ("gradient", "layer", "time")
    assert list(ds.layer.values) == [1, 2, 3, 4, 5]
    for name in ("effective_stress_zz", "layer_depth", "bed_height", "measured_gradient",
                 "darcy_velocity", "porosity"):
        v = ds[name]
        assert "units" in v.attrs and "long_name" in v.attrs, name
        assert np.isfinite(v.values).all(), name
    for attr in ("critical_gradient_theory", "porosity_initial", "particle_density", "fluid_density",
                 "fluid_viscosity", "config_sha256", "code_version"):
        assert attr in ds.attrs, attr
    # Terzaghi with the measured porosity: i_c = (Gs - 1)(1 - n)
    assert ds.attrs["critical_gradient_theory"] == pytest.approx(1.7 * (1 - ds.attrs["porosity_initial"]))
    for png in ("bed_height", "stress_profile", "stress_vs_gradient", "expansion_vs_gradient"):
        assert (tiny["out"] / "plots" / f"{png}.png").stat().st_size > 10_000


def test_tiny_ramp_run_produces_its_contract(tiny):
    """The ramp run (ramp: in config/tiny.yaml): ramp.nc with its stress path, the imposed schedule, the
    onsets said in words, CF attributes and no NaN; its figure and report; its run file the same
    contract as every gradient's plus the imposed pressure drop."""
    ramp = tiny["cfg"]["ramp"]
    ds = xr.open_dataset(tiny["out"] / "ramp.nc")
    t = ds.time.values
    schedule = ramp["gradient_to"] * np.clip(t / ramp["ramp_s"], 0, 1)
    np.testing.assert_allclose(ds.imposed_gradient.values, schedule, rtol=1e-12, atol=1e-12)
    assert ds.normalised_stress.dims == ("layer", "time") and list(ds.layer.values) == [1, 2, 3, 4, 5]
    for name in ds.data_vars:
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"], name
        assert np.isfinite(ds[name].values).all(), name
    for attr in ("critical_gradient_theory", "onset_note", "config_sha256", "code_version",
                 "ramp_rate_per_s"):
        assert attr in ds.attrs, attr
    with xr.open_dataset(tiny["out"] / "runs" / "ramp" / "run.nc") as run:
        assert run.imposed_pressure_drop.values[0] == 0.0 and run.imposed_pressure_drop.values[-1] > 0.0
    assert (tiny["out"] / "plots" / "stress_path.png").stat().st_size > 10_000
    assert "Onsets" in (tiny["out"] / "plots" / "ramp.md").read_text()


def test_rerun_is_a_no_op(tiny):
    r = subprocess.run([*tiny["cmd"], "-n", "-j2"], cwd=tiny["base"], capture_output=True, text=True)
    assert r.returncode == 0
    assert "Nothing to be done" in (r.stdout + r.stderr)


def _dataset_values(path: Path) -> dict:
    with xr.open_dataset(path) as ds:
        return {k: ds[k].values.copy() for k in ds.data_vars}


def test_killed_seep_run_resumes_to_the_uninterrupted_result(tiny, tmp_path):
    """Kill `python -m solver run` with SIGKILL after a checkpoint, rerun: the result equals an
    uninterrupted run's bitwise (same thread count)."""
    scene = yaml.safe_load((tiny["out"] / "runs" / "1.200" / "scene.yaml").read_text())
    # long enough that the run is still stepping when the first checkpoint appears: it is killed
    # at once (the checkpoint is written atomically), and a completed run removes its checkpoint
    scene["run"]["duration_s"] = 0.3
    scene["run"]["output_interval_s"] = 0.02
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene))
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    base = [sys.executable, "-m", "solver", "run", str(path), "--threads", "1"]
    r = subprocess.run([*base, "--out", str(tmp_path / "straight.nc")], env=env, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    ckpt = tmp_path / "run.ckpt"
    proc = subprocess.Popen([*base, "--out", str(tmp_path / "resumed.nc"), "--checkpoint", str(ckpt),
                             "--checkpoint-every", "0"], env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    killed = proc.poll() is None
    if killed:
        proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert killed, "the run finished before it could be killed; lengthen the scene"
    assert ckpt.exists() and not (tmp_path / "resumed.nc").exists()
    r = subprocess.run([*base, "--out", str(tmp_path / "resumed.nc"), "--checkpoint", str(ckpt)],
                       env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "resum" in r.stderr.lower()
    a, b = _dataset_values(tmp_path / "straight.nc"), _dataset_values(tmp_path / "resumed.nc")
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_report_has_the_plots_with_captions(tiny):
    """Issue 8 item 5: `snakemake --report` bundles the plots with captions that say how to read them."""
    html = tiny["base"] / "report.html"
    r = subprocess.run([*tiny["cmd"], "--report", str(html)], cwd=tiny["base"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    text = html.read_text(errors="replace")
    for png in ("bed_height.png", "stress_profile.png", "stress_vs_gradient.png",
                "expansion_vs_gradient.png"):
        assert png in text, png
    assert "Terzaghi" in text and "boiling" in text  # words of the captions (report/*.rst)
