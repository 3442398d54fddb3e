"""A scene may give accuracy targets instead of numerics (issue 7 item 3): `python -m solver check`
plans them on the committed measured table, says what it chose and why, and refuses a target no
measured point meets or explicit numerics that conflict with it."""

from pathlib import Path

import pytest
import yaml

from analysis.accuracy.plan import PLANNER_TABLE, choose, plan_numerics
from analysis.accuracy.table import load_table
from solver.cli import main
from solver.config import ConfigError
from solver.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
STORED = Path(__file__).parent / "data" / "accuracy_small.nc"


def _scene(tmp_path, accuracy, **numerics):
    d = yaml.safe_load((ROOT / "config/scenes/fixed_sphere_periodic.yaml").read_text())
    d["numerics"] = {"tau": 0.8, **numerics}
    d["accuracy"] = accuracy
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def _check(path, capsys):
    rc = main(["check", str(path)])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_planner_choice_on_stored_table():
    """Stored subset of a real run: a 5% drag target needs 8 cells per diameter (6 reaches 11.6% at
    best), and the cheaper front point it passes over misses the target."""
    pick = choose(STORED, "drag", 0.05)
    assert pick["settings"]["cells_per_diameter"] == 8.0 and pick["error"] <= 0.05
    drag = [r for r in load_table(STORED) if r["case"] == "drag"]
    assert min(r["error"] for r in drag if r["settings"]["cells_per_diameter"] == 6.0) > 0.05
    assert "next cheaper point" in pick["reason"]


def test_check_prints_choice_and_why(tmp_path, capsys):
    rc, out, err = _check(_scene(tmp_path, {"drag_error": 0.05}), capsys)
    assert rc == 0, err
    fields, _ = plan_numerics({"drag_error": 0.05}, PLANNER_TABLE)
    assert f"cells_per_diameter {fields['cells_per_diameter']}" in out
    for word in ("psm_weighting", "solid_fraction", "precision", "collision", "stencil", "why: cheapest",
                 "next cheaper point", "> target"):
        assert word in out, (word, out)
    cpd = float(out.split("cells per smallest diameter")[1].split()[0])
    assert cpd == pytest.approx(fields["cells_per_diameter"], rel=0.02)  # used by the derived numerics


def test_restitution_target_sets_dem_steps(tmp_path, capsys):
    rc, out, err = _check(_scene(tmp_path, {"restitution_error": 0.005}, cells_per_diameter=8), capsys)
    assert rc == 0, err
    assert "dem_steps_per_contact 50" in out  # 20 steps give 1.2% (Schwager & Poeschel reference)


def test_unreachable_target_names_best_error(tmp_path, capsys):
    rc, _, err = _check(_scene(tmp_path, {"drag_error": 0.001}), capsys)
    assert rc == 2 and "Traceback" not in err
    best = min(r["error"] for r in load_table(PLANNER_TABLE) if r["case"] == "drag")
    assert "accuracy.drag_error = 0.001: target drag error 0.001 is not reached" in err
    assert f"best {best:.3g}" in err
    assert "loosen the target or extend the accuracy grid" in err


def test_conflicting_explicit_numerics_refused(tmp_path, capsys):
    fields, _ = plan_numerics({"drag_error": 0.05}, PLANNER_TABLE)
    other = 6.0 if fields["cells_per_diameter"] != 6.0 else 8.0
    rc, _, err = _check(_scene(tmp_path, {"drag_error": 0.05}, cells_per_diameter=other), capsys)
    assert rc == 2
    assert (f"numerics.cells_per_diameter = {other!r} conflicts with accuracy.drag_error = 0.05, which "
            f"needs cells_per_diameter = {fields['cells_per_diameter']!r}") in err
    assert "remove numerics.cells_per_diameter or the target" in err
    rc, _, err = _check(_scene(tmp_path, {"drag_error": 0.05}, dx_m=0.00125), capsys)
    assert rc == 2 and "numerics.dx_m = 0.00125 conflicts" in err


def test_bad_target_value_is_named(tmp_path, capsys):
    rc, _, err = _check(_scene(tmp_path, {"drag_error": 2.0}), capsys)
    assert rc == 2 and "accuracy.drag_error = 2.0" in err


def test_sweep_column_may_use_a_target():
    """config/config.yaml's column with its explicit numerics replaced by a drag target: the planner
    fills them; the default config itself keeps its explicit numerics (no accuracy field)."""
    data = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    assert "accuracy" not in data["column"]
    keep = {k: data["column"]["numerics"][k] for k in ("viscosity_scaling", "tau_target")}
    data["column"]["numerics"] = keep
    data["column"]["accuracy"] = {"drag_error": 0.1}
    cfg = load_sweep(data)
    fields, _ = plan_numerics({"drag_error": 0.1}, PLANNER_TABLE)
    assert cfg.column.numerics.cells_per_diameter == fields["cells_per_diameter"]
    assert cfg.column.numerics.psm_weighting == fields["psm_weighting"]
    data["column"]["numerics"]["precision"] = "float64" if fields["precision"] == "float32" else "float32"
    with pytest.raises(ConfigError, match="column.numerics.precision = .* conflicts with accuracy"):
        load_sweep(data)
