"""The tiny sweep (config/tiny.yaml) run locally with ``snakemake -j2``, once per test session.

test_pipeline.py, test_notebook.py and test_slurm.py all read the same run: the ``tiny_sweep`` fixture
runs it into ``<basetemp>/tiny_local`` the first time it is asked for and hands back where it is.
"""

from __future__ import annotations

import importlib
import importlib.util
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).parents[2]
# the modules the Snakefile's rules run (python -m ...)
PIPELINE_MODULES = ("solver.warmup", "solver.coupling.run", "analysis.stress", "analysis.collect",
                    "analysis.plots")


def pipeline_missing() -> list[str]:
    """The pipeline modules not (yet) in the package; [] once `snakemake` can run the sweep."""
    missing = [m for m in PIPELINE_MODULES if importlib.util.find_spec(m) is None]
    if "solver.coupling.run" not in missing and not hasattr(importlib.import_module("solver.coupling.run"),
                                                            "run_scene"):
        missing.append("solver.coupling.run.run_scene")
    return missing


def write_tiny_config(base: Path) -> Path:
    """config/tiny.yaml with ``output_dir`` = ``base/results``, written to ``base/tiny.yaml``."""
    cfg = yaml.safe_load((ROOT / "config" / "tiny.yaml").read_text())
    cfg["output_dir"] = str(base / "results")
    base.mkdir(parents=True, exist_ok=True)
    path = base / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def snakemake_command(base: Path, configfile: Path) -> list[str]:
    """``snakemake`` on the project's Snakefile, working in ``base`` (add ``-j2``, ``-n``, ...)."""
    return [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(base),
            "--configfile", str(configfile)]


@dataclass(frozen=True)
class TinySweep:
    base: Path          # the working folder of the run
    configfile: Path    # base/tiny.yaml
    cfg: dict           # its content
    cmd: list[str]      # the snakemake command that ran it (without -j2)
    out: Path           # base/results

    @property
    def sweep(self) -> Path:
        return self.out / "sweep.nc"


@pytest.fixture(scope="session")
def tiny_sweep(tmp_path_factory) -> TinySweep:
    missing = pipeline_missing()
    if missing:
        pytest.skip(f"the tiny pipeline cannot run yet: {', '.join(missing)} not in the package")
    base = tmp_path_factory.getbasetemp() / "tiny_local"
    configfile = write_tiny_config(base) if not (base / "tiny.yaml").exists() else base / "tiny.yaml"
    cfg = yaml.safe_load(configfile.read_text())
    tiny = TinySweep(base=base, configfile=configfile, cfg=cfg, cmd=snakemake_command(base, configfile),
                     out=Path(cfg["output_dir"]))
    if not tiny.sweep.exists():
        proc = subprocess.run([*tiny.cmd, "-j2"], cwd=base, capture_output=True, text=True, timeout=900,
                              check=False)
        if proc.returncode != 0 or not tiny.sweep.exists():
            pytest.fail(f"local tiny sweep failed (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n"
                        f"{proc.stderr[-3000:]}")
    return tiny


@pytest.fixture
def tiny_config_writer():
    """:func:`write_tiny_config`, for tests that run the tiny sweep again in a folder of their own."""
    return write_tiny_config
