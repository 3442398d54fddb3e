"""The sweep contract (analysis/collect.py, issue 6 item 3) and the plots (analysis/plots.py)."""

import numpy as np
import pytest
import xarray as xr

from analysis import collect as collect_mod
from analysis import plots as plots_mod
from analysis.stress import main as stress_main

GS, RHO_F = 2.7, 1000.0
I_C_SC = (GS - 1.0) * (np.pi / 6.0)  # Terzaghi i_c for the simple-cubic test bed (n = 1 - pi/6)
GRADIENTS = [1.1, 0.0, 0.5, 0.8]     # deliberately unsorted


def stress_files(sc_run_factory, write_run, tmp_path, gradients=GRADIENTS, times=3, n=10):
    paths = []
    for gi in gradients:
        load = np.full(times, max(0.0, 1.0 - gi / I_C_SC))
        run = sc_run_factory(n=n, load=load, gradient=np.full(times, gi), darcy=np.full(times, 1e-3 * gi))
        run_path = write_run(run, name=f"run_{gi}.nc", config={"gradient": gi})
        out = tmp_path / f"stress_{gi}.nc"
        stress_main([str(run_path), "--out", str(out)])
        paths.append(out)
    return paths


@pytest.fixture
def sweep_path(sc_run_factory, write_run, tmp_path):
    inputs = stress_files(sc_run_factory, write_run, tmp_path)
    out = tmp_path / "results" / "sweep.nc"
    args = ["--gradients", *map(str, GRADIENTS), "--inputs", *map(str, inputs), "--out", str(out)]
    assert collect_mod.main(args) == 0
    return out


def test_sweep_contract(sweep_path):
    with xr.open_dataset(sweep_path, decode_times=False) as ds:
        assert dict(ds.sizes) == {"gradient": 4, "layer": 5, "time": 3}
        assert list(ds.gradient.values) == sorted(GRADIENTS)
        assert list(ds.layer.values) == [1, 2, 3, 4, 5]
        dims = {
            "effective_stress_zz": ("gradient", "layer", "time"),
            "layer_depth": ("layer",),
            "bed_height": ("gradient", "time"),
            "measured_gradient": ("gradient", "time"),
            "darcy_velocity": ("gradient", "time"),
            "porosity": ("gradient", "time"),
            "bed_dispersed": ("gradient", "time"),
            "lid_pressure": ("gradient", "time"),
            # Terzaghi on the actual specimen and the checks behind it (analysis/stress.py)
            "terzaghi_stress_zz": ("gradient", "layer", "time"),
            "buoyant_weight_above": ("gradient", "layer", "time"),
            "excess_pore_pressure": ("gradient", "layer", "time"),
            "seepage_force_above": ("gradient", "layer", "time"),
            "love_weber_zz_by_centre": ("gradient", "layer", "time"),
            "layer_displacement": ("gradient", "layer", "time"),
        }
        units = {"effective_stress_zz": "Pa", "layer_depth": "m", "bed_height": "m", "measured_gradient": "1",
                 "darcy_velocity": "m s-1", "porosity": "1", "bed_dispersed": "1", "lid_pressure": "Pa",
                 "terzaghi_stress_zz": "Pa",
                 "buoyant_weight_above": "Pa", "excess_pore_pressure": "Pa", "seepage_force_above": "Pa",
                 "love_weber_zz_by_centre": "Pa", "layer_displacement": "m"}
        for name, d in dims.items():
            assert ds[name].dims == d, name
            assert ds[name].attrs["units"] == units[name], name
        for name, var in {**ds.data_vars, **ds.coords}.items():
            assert var.attrs.get("long_name"), name
            if var.dtype.kind in "fiu":
                assert var.attrs.get("units"), name
                assert np.all(np.isfinite(var.values)), name
        for attr in ("critical_gradient_theory", "porosity_initial", "particle_density", "fluid_density",
                     "fluid_viscosity", "config_sha256", "code_version", "run_config_sha256"):
            assert attr in ds.attrs, attr
        # Terzaghi i_c from the measured initial porosity of the SC bed: (Gs - 1)(1 - n0), n0 = 1 - pi/6
        assert ds.attrs["porosity_initial"] == pytest.approx(1 - np.pi / 6, rel=1e-12)
        assert ds.attrs["critical_gradient_theory"] == pytest.approx(I_C_SC, rel=1e-12)
        assert len(ds.attrs["run_config_sha256"].split()) == 4
        # rows follow the sorted gradients: the measured gradient equals the coordinate
        np.testing.assert_allclose(ds.measured_gradient.values[:, -1], ds.gradient.values, atol=1e-12)
        # the top layer's stress falls with i as (1 - i/i_c), clipped at 0
        top = ds.effective_stress_zz.sel(layer=1).values[:, 0]
        np.testing.assert_allclose(top / top[0], np.maximum(0, 1 - ds.gradient.values / I_C_SC), atol=1e-12)


def test_collect_refuses_mismatched_time_axes(sc_run_factory, write_run, tmp_path):
    a = stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.2], times=3)
    b = stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.4], times=2)
    with pytest.raises(ValueError, match="share the output times"):
        collect_mod.write_sweep([0.2, 0.4], [a[0], b[0]], tmp_path / "sweep.nc")
    assert not (tmp_path / "sweep.nc").exists()


def test_collect_refuses_count_mismatch_and_duplicates(sc_run_factory, write_run, tmp_path):
    files = stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.2, 0.4])
    with pytest.raises(ValueError, match="one stress file per gradient"):
        collect_mod.write_sweep([0.2], files, tmp_path / "sweep.nc")
    with pytest.raises(ValueError, match="duplicates"):
        collect_mod.write_sweep([0.2, 0.2], files, tmp_path / "sweep.nc")


def test_collect_refuses_different_packings(sc_run_factory, write_run, tmp_path):
    a = stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.2], n=10)
    b = stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.4], n=15)
    with pytest.raises(ValueError, match="same packing"):
        collect_mod.write_sweep([0.2, 0.4], [a[0], b[0]], tmp_path / "sweep.nc")


def test_plots_are_written_and_nonempty(sweep_path, tmp_path):
    outdir = tmp_path / "plots"
    assert plots_mod.main([str(sweep_path), "--outdir", str(outdir), "--time", "1.0"]) == 0
    names = ["bed_height.png", "stress_profile.png", "stress_vs_gradient.png", "expansion_vs_gradient.png",
             "gradient_and_darcy.png"]
    for name in names:
        data = (outdir / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
        assert len(data) > 10_000, name
    report = (outdir / "report.md").read_text()
    assert "i_c = 0.8901" in report
    assert report.endswith("## Run warnings\n\nnone\n")
    assert not list(outdir.glob(".*.tmp"))


def test_bed_height_plot_marks_dispersed_outputs(sweep_path, tmp_path):
    """A sweep whose bed boiled apart at some outputs (bed_dispersed = 1, analysis/bed.py) still plots;
    the bed-height figure marks those outputs (here: differs from the same figure without them)."""
    with xr.open_dataset(sweep_path, decode_times=False) as ds:
        ds = ds.load()
    assert not ds.bed_dispersed.values.any()  # the simple-cubic stacks stay beds
    plain = plots_mod.make_plots(ds, tmp_path / "a", time=1.0)[0].read_bytes()
    ds["bed_dispersed"].values[-1, -1] = 1
    marked = plots_mod.make_plots(ds, tmp_path / "b", time=1.0)[0].read_bytes()
    assert marked[:8] == b"\x89PNG\r\n\x1a\n" and marked != plain


def test_bed_height_plot_marks_outputs_against_the_lid(sweep_path, tmp_path):
    """Outputs where grains press on the DEM lid (lid_pressure > 0: the column's headroom is spent) are
    marked in the bed-height figure and named in the report."""
    with xr.open_dataset(sweep_path, decode_times=False) as ds:
        ds = ds.load()
    assert np.all(ds.lid_pressure.values == 0.0)  # the stacks stand free of the lid
    plain = plots_mod.make_plots(ds, tmp_path / "a", time=1.0)
    ds["lid_pressure"].values[-1, 1:] = 12.5
    marked = plots_mod.make_plots(ds, tmp_path / "b", time=1.0)
    assert marked[0].read_bytes() != plain[0].read_bytes()
    expansion = [p for p in marked if p.name == "expansion_vs_gradient.png"][0]  # marked at t = 1 s too
    assert expansion.read_bytes() != [p for p in plain if p.name == expansion.name][0].read_bytes()
    assert "- i = 1.1: grains press on the lid from t = 0.5 s" in marked[-1].read_text()
    assert "no grain reached the lid" in plain[-1].read_text()


def test_every_gradient_gets_its_own_colour_band():
    """Dense sweeps near i_c: the colour is the gradient's rank, not its value, so neighbours such as
    1.0 / 1.05 / 1.1 differ as much as 0 / 0.5 (evenly spread bands over the colour map)."""
    g = np.array([0.0, 0.5, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.25])
    index = plots_mod.gradient_norm(g)(g)
    assert len(set(index.tolist())) == g.size
    np.testing.assert_allclose(np.diff(index), np.diff(index)[0], atol=1)


def test_plot_time_off_the_record_refused(sweep_path, tmp_path, capsys):
    with pytest.raises(ValueError, match="not on the record"):
        plots_mod.make_plots(xr.open_dataset(sweep_path).load(), tmp_path / "p", time=10.0)
    with pytest.raises(SystemExit) as exc:  # the CLI: exit 2, one line naming the time and the record
        plots_mod.main([str(sweep_path), "--outdir", str(tmp_path / "p"), "--time", "10"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--time 10.0 s is not on the record [0, 1] s" in err and "Traceback" not in err


def test_profile_time_stored_by_collect_is_the_default_of_plots_and_floors(sc_run_factory, write_run,
                                                                            tmp_path, capsys):
    """collect --profile-time T stores T (attribute profile_time_s, analysis.profile_time_s of the
    config); the plots and the floors then use it when no --time is given. A T off the record is
    refused by collect (exit 2, one line)."""
    from analysis import floors as floors_mod

    inputs = [str(p) for p in stress_files(sc_run_factory, write_run, tmp_path, gradients=[0.0, 0.5])]
    out = tmp_path / "sweep.nc"
    args = ["--gradients", "0", "0.5", "--inputs", *inputs, "--out", str(out)]
    assert collect_mod.main([*args, "--profile-time", "0.5"]) == 0
    with xr.open_dataset(out) as ds:
        assert ds.attrs["profile_time_s"] == 0.5
    assert floors_mod.default_time(xr.open_dataset(out)) == 0.5
    plots_mod.main([str(out), "--outdir", str(tmp_path / "p")])
    assert "values at t = 0.5 s" in (tmp_path / "p" / "report.md").read_text()
    with pytest.raises(SystemExit) as exc:
        collect_mod.main([*args, "--profile-time", "7"])
    assert exc.value.code == 2
    assert "analysis.profile_time_s: 7.0 s is not on the record" in capsys.readouterr().err


def test_run_warnings_reach_the_sweep_by_gradient(sc_run_factory, write_run, tmp_path):
    """A seepage run's warnings (solver.coupling.run, attribute run_warnings) pass through the stress
    file into sweep.nc, keyed by gradient after the gradients are sorted (runs without any are left
    out), and into the report."""
    import json

    MSG = "density variation drho/rho reached 0.031 (t = 0.1 s), above max_density_variation = 0.02"
    paths = []
    for gi in (1.1, 0.5):
        run = sc_run_factory(n=10, load=np.full(3, max(0.0, 1.0 - gi / I_C_SC)), gradient=np.full(3, gi),
                             darcy=np.full(3, 1e-3 * gi))
        if gi > 1.0:
            run.ds.attrs["run_warnings"] = json.dumps([MSG])
        out = tmp_path / f"stress_{gi}.nc"
        stress_main([str(write_run(run, name=f"run_{gi}.nc", config={"gradient": gi})), "--out", str(out)])
        paths.append(out)
    sweep = collect_mod.write_sweep([1.1, 0.5], paths, tmp_path / "sweep.nc")
    with xr.open_dataset(sweep, decode_times=False) as ds:
        assert json.loads(ds.attrs["run_warnings"]) == {"1.1": [MSG]}
    # and the report says so
    assert plots_mod.main([str(sweep), "--outdir", str(tmp_path / "plots"), "--time", "1.0"]) == 0
    assert f"## Run warnings\n\n- i = 1.1: {MSG}\n" in (tmp_path / "plots" / "report.md").read_text()


def test_the_resolved_sweep_config_is_in_the_provenance(sc_run_factory, write_run, tmp_path):
    """``--sweep-config`` (the Snakefile's config/sweep.yaml): stored whole in ``config_json``, so the
    sweep file carries the resolved config and its hash (``config_sha256``) like every run file."""
    import json

    import yaml

    paths = []
    for gi in (0.2, 0.4):
        run = sc_run_factory(n=10, load=np.full(3, 1.0 - gi / I_C_SC), gradient=np.full(3, gi),
                             darcy=np.full(3, 1e-3 * gi))
        out = tmp_path / f"stress_{gi}.nc"
        stress_main([str(write_run(run, name=f"run_{gi}.nc", config={"gradient": gi})), "--out", str(out)])
        paths.append(out)
    resolved = {"study": "sand_boiling", "gradients": [0.2, 0.4], "threads": {"pack": 2, "seep": 1}}
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(yaml.safe_dump(resolved))
    sweep = collect_mod.write_sweep([0.2, 0.4], paths, tmp_path / "sweep.nc", sweep_config=cfg)
    with xr.open_dataset(sweep, decode_times=False) as ds:
        assert json.loads(ds.attrs["config_json"])["sweep"] == resolved
        assert len(ds.attrs["config_sha256"]) == 64
    with pytest.raises(ValueError, match="cannot be read as YAML"):
        cfg.write_text("a: [1, 2")
        collect_mod.write_sweep([0.2, 0.4], paths, tmp_path / "sweep2.nc", sweep_config=cfg)
