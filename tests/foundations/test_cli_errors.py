"""Bad command-line input to the benchmark and plot commands is a usage error (exit 2) that names the
option, the value and what is allowed -- never a traceback (developers' guide: bad input)."""

import pytest

from analysis import collect, plots, stress
from analysis.accuracy import __main__ as accuracy_cli
from solver import cli as solver_cli
from solver import warmup
from solver.bench import compile as bench_compile
from solver.bench import coupled as bench_coupled
from solver.bench import dem as bench_dem
from solver.bench import lbm as bench_lbm
from solver.bench import stream as bench_stream
from solver.io import vtk


@pytest.mark.parametrize(("main", "argv", "names"), [
    (bench_lbm.main, ["--layouts", "foo"], "--layouts"),
    (bench_lbm.main, ["--stencils", "D3Q27"], "--stencils"),
    (bench_lbm.main, ["--precisions", "float16"], "--precisions"),
    (bench_lbm.main, ["--size", "1"], "--size"),
    (bench_lbm.main, ["--threads", "0"], "--threads 0: must lie in [1,"),
    (bench_lbm.main, ["--threads", "999"], "--threads 999: must lie in [1,"),
    (bench_compile.main, ["--stencils", "X"], "--stencils"),
    (bench_compile.main, ["--jobs", "0"], "--jobs"),
    (bench_compile.main, ["--jobs", "two"], "--jobs"),
    (bench_coupled.main, ["--cells-per-side", "0"], "--cells-per-side"),
    (bench_coupled.main, ["--remap-cells", "0.5"], "--remap-cells"),
    (bench_dem.main, ["--steps", "0"], "--steps"),
    (bench_stream.main, ["--mib", "0"], "--mib"),
    (plots.main, ["/nonexistent/sweep.nc", "--outdir", "/tmp/x"], "does not exist"),
    (collect.main, ["--gradients", "0.5", "--inputs", "/nonexistent/stress.nc", "--out", "/tmp/x.nc"],
     "stress file '/nonexistent/stress.nc' does not exist"),
    (warmup.main, ["--column", "/nonexistent/column.yaml"], "--column '/nonexistent/column.yaml'"),
    (solver_cli.main, ["run", "config/scenes/seepage_column.yaml", "--out", "/tmp/x.nc", "--threads", "0"],
     "--threads: 0: needs at least 1 thread"),
    (solver_cli.main, ["pack", "config/tiny.yaml", "--out", "/tmp/x.nc", "--threads", "-3"],
     "--threads: -3: needs at least 1 thread"),
    (solver_cli.main, ["run", "config/scenes/seepage_column.yaml", "--out", "/tmp/x.nc", "--checkpoint",
                       "/tmp/c.nc", "--checkpoint-every", "-5"], "must be >= 0 (0: every step)"),
    (stress.main, ["config/tiny.yaml", "--out", "/tmp/x.nc"], "not a netCDF run file"),
    (vtk.main, ["config/tiny.yaml", "--out", "/tmp/x"], "not a netCDF run file"),
    (collect.main, ["--gradients", "0.5", "--inputs", "config/tiny.yaml", "--out", "/tmp/x.nc"],
     "config/tiny.yaml: not a netCDF stress file"),
    (vtk.main, ["/nonexistent/run.nc", "--out", "/tmp/x"], "does not exist"),
    (plots.main, ["config/tiny.yaml", "--outdir", "/tmp/x"], "not a netCDF file; it reads as text"),
])
def test_bad_option_is_a_usage_error(main, argv, names, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert names in capsys.readouterr().err


def test_accuracy_cli_names_a_yaml_given_for_its_table(capsys):
    argv = ["choose", "config/tiny.yaml", "--case", "drag", "--target", "0.05"]
    assert accuracy_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "config/tiny.yaml: not a netCDF accuracy table" in err and "IO backends" not in err


def test_accuracy_cli_names_a_missing_table_without_a_traceback(capsys):
    argv = ["choose", "/nonexistent/accuracy.nc", "--case", "drag", "--target", "0.05"]
    assert accuracy_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "analysis.accuracy choose" in err and "/nonexistent/accuracy.nc" in err and "Traceback" not in err


def test_checkpoint_interval_without_a_checkpoint_or_from_a_bad_environment(monkeypatch, capsys):
    """`--checkpoint-every` without `--checkpoint` would do nothing, and $SANDBOIL_CHECKPOINT_INTERVAL
    that is not a number of seconds >= 0 would checkpoint at every step or crash: both exit 2 before
    the run starts, naming the option or the variable and the fix."""
    scene = "config/scenes/seepage_column.yaml"
    assert solver_cli.main(["run", scene, "--out", "/tmp/never.nc", "--checkpoint-every", "5"]) == 2
    assert "without --checkpoint" in capsys.readouterr().err
    for bad in ("abc", "-1", "nan"):
        monkeypatch.setenv("SANDBOIL_CHECKPOINT_INTERVAL", bad)
        argv = ["run", scene, "--out", "/tmp/never.nc", "--checkpoint", "/tmp/never_ck.nc"]
        assert solver_cli.main(argv) == 2
        assert "$SANDBOIL_CHECKPOINT_INTERVAL" in capsys.readouterr().err


def test_an_output_that_could_not_be_written_is_refused_before_the_run(tmp_path, capsys):
    """An existing folder given as --out (or --checkpoint), a file given as --paraview's folder, or a
    folder that cannot be made: exit 2 before any work, naming the option and the fix (a folder as --out
    used to run the whole scene and then fail in os.replace, the run lost)."""
    scene = "config/scenes/seepage_column.yaml"
    folder, afile = tmp_path / "a_folder", tmp_path / "a_file"
    folder.mkdir()
    afile.write_text("x")
    cases = [
        (["run", scene, "--out", str(folder)], "--out", "is a folder"),
        (["run", scene, "--out", str(tmp_path / "r.nc"), "--checkpoint", str(folder)], "--checkpoint",
         "is a folder"),
        (["run", scene, "--out", str(tmp_path / "r.nc"), "--paraview", str(afile)], "--paraview",
         "is a file"),
        (["run", scene, "--out", str(afile / "r.nc")], "--out", "cannot make the folder"),
        (["pack", "config/tiny.yaml", "--out", str(folder)], "--out", "is a folder"),
    ]
    for argv, flag, what in cases:
        assert solver_cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert flag in err and what in err, err
    assert not (tmp_path / "r.nc").exists()


def test_analysis_outputs_are_checked_before_the_analysis(tmp_path, capsys):
    """The analysis commands refuse a folder given for their output file (a file for plots' folder)
    before reading their inputs: exit 2 naming the option (they ended in a traceback from os.replace)."""
    from analysis import ramp

    folder, afile = tmp_path / "a_folder", tmp_path / "a_file"
    folder.mkdir()
    afile.write_text("x")
    inp = str(afile)  # an input that exists (never read: the output is refused first)
    cases = [
        (stress.main, [inp, "--out", str(folder)], "--out"),
        (collect.main, ["--gradients", "0.5", "--inputs", inp, "--out", str(folder)], "--out"),
        (plots.main, [inp, "--outdir", str(afile)], "--outdir"),
        (ramp.main, [inp, "--ramp", inp, "--out", str(tmp_path / "r.nc"), "--plot", str(folder)], "--plot"),
    ]
    nc = tmp_path / "run.nc"  # netCDF's magic: the output check is reached
    nc.write_bytes(b"\x89HDF\r\n\x1a\n")
    cases.append((vtk.main, [str(nc), "--out", str(afile)], "--out"))
    for main, argv, flag in cases:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err
        assert exc.value.code == 2 and flag in err and ("is a folder" in err or "is a file" in err), err


def test_collect_names_a_run_file_given_for_a_stress_file(tmp_path, capsys):
    """A netCDF that is not a stress file (a run file, say) is named with what it lacks (it was a
    KeyError traceback deep in collect)."""
    import numpy as np
    import xarray as xr

    run_like = tmp_path / "run.nc"
    xr.Dataset({"position": (("time", "particle", "axis"), np.zeros((2, 1, 3)))}).to_netcdf(run_like)
    with pytest.raises(SystemExit) as exc:
        collect.main(["--gradients", "0.5", "--inputs", str(run_like), "--out", str(tmp_path / "s.nc")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "lacks ['effective_stress_zz'" in err and "not a stress file" in err
