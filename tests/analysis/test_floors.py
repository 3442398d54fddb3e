"""The physics floors of issue 6 item 5 (analysis/floors.py) on hand-made sweeps: they pass a sweep that
obeys Terzaghi and fail one that does not (each criterion on its own)."""

import numpy as np
import pytest
import xarray as xr

from analysis.floors import evaluate, main

I_C = 0.98
GAMMA_W = 1000.0 * 9.81
DEPTH = np.array([0.005, 0.015, 0.025, 0.035, 0.045])


def make_sweep(gradients=(0.0, 0.5, 0.8, 1.05, 1.25), stress_factor=None, height_change=None,
               residual=0.05):
    """Terzaghi exactly below i_c (sigma' = (i_c - i) gamma_w z, the specimen value likewise), a residual
    fraction of gamma' z above it; bed height H0 (1 + height_change(i)) at the last time."""
    g = np.asarray(gradients, dtype=float)
    terz = np.maximum(0.0, (I_C - g)[:, None] * GAMMA_W * DEPTH[None, :])
    stress = np.where(g[:, None] < I_C, terz, residual * I_C * GAMMA_W * DEPTH[None, :])
    if stress_factor is not None:
        stress = stress * stress_factor
    change = np.where(g < I_C, 0.0, 0.025) if height_change is None else np.asarray(height_change)
    H0 = 0.05
    H = np.stack([np.full_like(g, H0), H0 * (1 + change)], axis=1)
    both = np.stack([stress, stress], axis=2)
    ds = xr.Dataset(
        {
            "effective_stress_zz": (("gradient", "layer", "time"), both, {"units": "Pa"}),
            "terzaghi_stress_zz": (("gradient", "layer", "time"),
                                   np.stack([terz, np.where(terz > 0, terz, -1.0)], axis=2), {"units": "Pa"}),
            "layer_depth": (("layer",), DEPTH, {"units": "m"}),
            "bed_height": (("gradient", "time"), H, {"units": "m"}),
        },
        coords={"gradient": g, "layer": np.arange(1, 6), "time": [0.0, 0.2]},
        attrs={"critical_gradient_theory": I_C, "fluid_density": 1000.0, "gravity": 9.81},
    )
    return ds


def test_a_sweep_that_obeys_terzaghi_meets_every_floor():
    rows = evaluate(make_sweep(), time=0.2)
    assert [r.regime for r in rows] == ["below", "below", "below", "above", "above"]
    assert all(r.ok for r in rows), [r.failures for r in rows]


def test_bed_mean_against_the_line_weights_layers_by_depth():
    """sum sigma'_k / sum (i_c - i) gamma_w z_k: 1 for Terzaghi's line; a top layer carrying twice the
    line moves it by its depth share only (DEPTH = 0.5 ... 4.5 cm: z_1 / sum z = 1 / 25)."""
    rows = evaluate(make_sweep(), time=0.2)
    assert [r.bed_ratio_line for r in rows[:3]] == pytest.approx([1.0, 1.0, 1.0], rel=1e-12)
    assert np.isnan(rows[3].bed_ratio_line)  # above i_c the line is zero
    f = np.ones((5, 5))
    f[2, 0] = 2.0  # i = 0.8, layer 1 at twice the line
    row = evaluate(make_sweep(stress_factor=f), time=0.2)[2]
    assert row.ratio_line[0] == pytest.approx(2.0)
    assert row.bed_ratio_line == pytest.approx(1.0 + DEPTH[0] / DEPTH.sum(), rel=1e-12)


def test_the_regimes_follow_0_9_and_1_06_i_c():
    rows = evaluate(make_sweep(gradients=(0.9 * I_C, 0.9 * I_C + 1e-6, 1.06 * I_C - 1e-6, 1.06 * I_C)))
    assert [r.regime for r in rows] == ["below", "transition", "transition", "above"]


@pytest.mark.parametrize("factor, ok", [(1.149, True), (1.151, False), (0.851, True), (0.849, False)])
def test_one_layer_off_terzaghi_by_more_than_15_percent_fails(factor, ok):
    f = np.ones((5, 5))
    f[1, 3] = factor  # i = 0.5, layer 4
    rows = evaluate(make_sweep(stress_factor=f))
    assert rows[1].ok is ok
    assert all(r.ok for k, r in enumerate(rows) if k != 1)


def test_bed_height_floors_fail():
    rows = evaluate(make_sweep(height_change=[0.0, 0.006, 0.0, 0.019, 0.03]))
    assert [r.ok for r in rows] == [True, False, True, False, True]


def test_stress_that_does_not_collapse_above_i_c_fails():
    rows = evaluate(make_sweep(residual=0.2))
    assert [r.ok for r in rows] == [True, True, True, False, False]
    assert rows[3].residual_stress == pytest.approx(0.2)


def test_a_bed_pressed_against_the_lid_fails_in_both_regimes():
    """Grains pressing on the DEM lid at the evaluated time (lid_pressure > 0): the bed is confined, so
    neither regime's floor can be judged there -- it fails with the cause and the fix; an earlier time
    without lid contact is judged as usual; the transition band has no floor."""
    ds = make_sweep(gradients=(0.5, 1.0, 1.25))
    ds["lid_pressure"] = (("gradient", "time"), np.array([[0.0, 3.0]] * 3), {"units": "Pa"})
    rows = evaluate(ds, time=0.2)
    assert [r.regime for r in rows] == ["below", "transition", "above"]
    assert [r.ok for r in rows] == [False, True, False]
    assert "lid" in rows[0].failures[0] and "headroom_diameters" in rows[0].failures[0]
    assert all(r.ok for r in evaluate(ds, time=0.0)[:1])


def test_cli_exit_status(tmp_path, capsys):
    good, bad = tmp_path / "good.nc", tmp_path / "bad.nc"
    make_sweep().to_netcdf(good)
    make_sweep(residual=0.3).to_netcdf(bad)
    assert main([str(good), "--time", "0.2"]) == 0
    assert main([str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FLOOR NOT MET" in out and "sigma'/Terzaghi(specimen)" in out


def test_cli_refuses_a_time_off_the_record_without_a_traceback(tmp_path, capsys):
    good = tmp_path / "good.nc"
    make_sweep().to_netcdf(good)
    with pytest.raises(SystemExit) as exit_:
        main([str(good), "--time", "5"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--time 5.0 s is not on the record" in err and "pick a time inside it" in err


def test_cli_names_a_missing_or_foreign_file(tmp_path, capsys):
    """Bad input: a clear usage error (exit 2) naming the file and the fix, never a traceback."""
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "nope.nc")])
    assert exc.value.code == 2
    assert "does not exist" in capsys.readouterr().err
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", np.zeros(2))}).to_netcdf(other)
    with pytest.raises(SystemExit) as exc:
        main([str(other)])
    assert exc.value.code == 2
    assert "not a sweep file" in capsys.readouterr().err
