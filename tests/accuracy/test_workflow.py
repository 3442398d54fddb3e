"""Accuracy workflow: it plans, its config is validated, and one cheap case of each kind runs for real."""

import math
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.accuracy.cases import ZICK_HOMSY_SC, run_case
from analysis.accuracy.config import AccuracyConfig, load_accuracy

ROOT = Path(__file__).resolve().parents[2]


def test_snakemake_dry_run_plans_accuracy(tmp_path):
    smk = str(ROOT / "workflow/accuracy.smk")
    cmd = [sys.executable, "-m", "snakemake", "-n", "-F", "-s", smk, "-d", str(ROOT), "--nolock", "accuracy"]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    for rule in ("accuracy_case", "accuracy_collect", "accuracy_solver_limits", "accuracy_plots"):
        assert rule in out.stdout, rule  # the whole chain, down to the limits table solver/limits.py loads


def test_committed_config_is_valid_and_bad_field_is_named(tmp_path):
    assert isinstance(load_accuracy(ROOT / "config/accuracy.yaml"), AccuracyConfig)
    bad = tmp_path / "a.yaml"
    bad.write_text("stability_lbm:\n  tau_minus_half: [0.0, 0.1]\n")
    with pytest.raises(ValueError, match="tau_minus_half"):
        load_accuracy(bad)


def test_cheap_drag_case_gives_finite_error():
    """Coarsest drag point (6.2 cells/d): a real coupled PSM run. The partially saturated shell leaks,
    so the uncalibrated drag lies below Zick & Homsy (audit in tests/coupling/test_validation.py)."""
    r = run_case("drag", dict(concentration=0.125, cells_per_diameter=6, weighting="noble_torczynski",
                              solid_fraction="overlap", precision="float64", collision="TRT", tau=0.8,
                              viscous_times=3.0))
    assert math.isfinite(r["error"]) and r["cell_updates"] > 0
    assert r["value"] < ZICK_HOMSY_SC[0.125]


def test_poiseuille_trt_case_is_exact():
    """TRT magic 3/16 makes the bounce-back Poiseuille parabola exact (Ginzburg et al. 2008)."""
    r = run_case("poiseuille", dict(resolution=8, stencil="D3Q19", collision="TRT", precision="float64",
                                    tau=0.8))
    assert r["error"] < 1e-8


def test_restitution_case_at_50_steps_meets_dem_floor():
    """Issue 4 floor: restitution within 0.5% of the target at dt = t_c / 50."""
    r = run_case("restitution", dict(restitution=0.5, steps_per_contact=50))
    assert r["error"] < 5e-3


def test_dem_energy_blows_up_beyond_verlet_limit():
    """Velocity Verlet on a linear spring is unstable for dt > 2/omega = (2/pi) t_c: at t_c/dt = 1.5 the
    elastic gas must blow up, at t_c/dt = 20 it must keep energy to 1%."""
    assert run_case("stability_dem", dict(steps_per_contact=1.5, contact_times=100))["unstable"]
    assert run_case("stability_dem", dict(steps_per_contact=20, contact_times=100))["error"] < 0.01


def test_permeability_case_within_kozeny_carman_spread():
    """Packed bed, porosity 0.40, 8 cells/d, tau 0.6, paper weighting: Kozeny-Carman's constant 180
    fits random monodisperse packings within ~20% (Carman 1937; Bear 1972), the issue-5 tolerance."""
    r = run_case("permeability", dict(spheres=64, porosity=0.40, seed=0, cells_per_diameter=8,
                                      weighting="paper", solid_fraction="overlap", precision="float32",
                                      collision="TRT", tau=0.6, steps=800))
    assert r["porosity_measured"] == pytest.approx(0.40, abs=2e-3)
    assert r["error"] < 0.2
