"""The one table of stability and accuracy limits used to refuse scenes.

The values come from ``solver/limits_measured.json``, which ``snakemake -j2 accuracy`` regenerates
(rule ``accuracy_solver_limits`` of workflow/accuracy.smk) from the stability map and the accuracy
cases: every measured value is the edge of a real solver run, at the criterion of
``config/accuracy.yaml`` (``criteria``). A limit the file does not give falls back to the literature
value of :data:`LITERATURE`. Each entry of the file says where its value came from; ``python -m solver
check`` prints the values used. A scene may tighten or loosen a limit in ``numerics.limits``.

Where each limit comes from
---------------------------
- ``tau_min_bgk``, ``tau_min_trt``: measured, case ``stability_lbm`` (3-D Taylor-Green vortex, 32^3,
  1500 steps): the smallest grid tau stable at every lattice velocity up to ``max_lattice_velocity``.
  Literature fallback 0.55 / 0.51: BGK loses stability as tau -> 1/2 (Krüger et al., *The Lattice
  Boltzmann Method*, Springer 2017, §4.4); TRT with Lambda = 3/16 is stable closer to 1/2 (Ginzburg,
  d'Humières & Kuzmin 2010) -- the map finds it no more stable than BGK on the vortex at u = 0.1.
- ``max_density_variation``: measured, case ``pressure_channel`` (channel between two pressure faces):
  the drho/rho at which the Darcy (volume-flux) velocity error reaches ``criteria.darcy_error``, from
  the error against drho/rho interpolated between grid points (the error is ~ drho/(2 rho): the mean
  density in the channel). Fallback 0.02, "a few percent" (Krüger §4.5).
- ``min_dem_steps_per_contact``: measured, cases ``stability_dem`` (undamped elastic gas, energy error
  <= ``criteria.dem_energy_error``) and ``restitution`` (head-on impact, restitution error <=
  ``criteria.restitution_error``): the smallest grid value meeting both. Fallback 20 (O'Sullivan &
  Bray 2004, Eng. Comput. 21).
- ``min_cells_per_diameter``: measured, case ``drag`` (Zick & Homsy 1982 periodic array, uncalibrated
  radius): the smallest grid resolution from which *every* measured setting (PSM weighting, solid
  fraction estimate, precision) meets ``criteria.drag_error``. Fallback 5 (Strack & Cook 2007).
- ``max_lattice_velocity``: literature, 0.1 -- an O(Ma^2) accuracy bound (Krüger §3.5); the map finds
  the vortex stable to u = 0.2, so this is not a stability edge.
- ``tau_max_bgk``, ``tau_max_trt``: literature, 1.0 / 3.0 -- the BGK wall location and permeability
  depend on tau and stay within a few percent for tau <~ 1 (Pan, Luo & Miller 2006, Comput. Fluids 35).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = ["LIMITS", "LITERATURE", "MEASURED_FILE", "SOURCES", "LimitTable", "limits_for", "load_limits"]

MEASURED_FILE = Path(__file__).with_name("limits_measured.json")


@dataclass(frozen=True)
class LimitTable:
    max_lattice_velocity: float = 0.1
    max_density_variation: float = 0.02
    tau_min_bgk: float = 0.55
    tau_min_trt: float = 0.51
    tau_max_bgk: float = 1.0
    tau_max_trt: float = 3.0
    min_dem_steps_per_contact: float = 20.0
    min_cells_per_diameter: float = 5.0

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


LITERATURE = LimitTable()  # the documented fallback (sources in the module docstring)


def load_limits(path: str | Path = MEASURED_FILE) -> tuple[LimitTable, dict[str, str]]:
    """(table, source of each value) from the measured file; literature where it gives nothing."""
    values = LITERATURE.as_dict()
    sources = {k: "literature (solver/limits.py docstring)" for k in values}
    path = Path(path)
    if not path.exists():
        return LITERATURE, sources
    try:
        entries = json.loads(path.read_text())["limits"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a limits table ({exc}); regenerate it with `snakemake -j2 accuracy` "
                         "or delete it to use the literature values") from None
    for name, entry in entries.items():
        value = entry.get("value") if isinstance(entry, dict) else None
        ok = isinstance(value, (int, float)) and math.isfinite(value) and value > 0
        if name not in values or not ok:
            raise ValueError(f"{path}: limits.{name} = {entry!r}: need a known limit ({', '.join(values)}) "
                             "with a finite positive value; regenerate it with `snakemake -j2 accuracy`")
        values[name], sources[name] = float(value), str(entry.get("source", "measured"))
    return LimitTable(**values), sources


LIMITS, SOURCES = load_limits()


@dataclass(frozen=True)
class ActiveLimits:
    """The limits that apply to one scene (collision-specific, with the scene's overrides)."""

    max_lattice_velocity: float
    max_density_variation: float
    tau_min: float
    tau_max: float
    min_dem_steps_per_contact: float
    min_cells_per_diameter: float


def limits_for(collision: str, overrides=None) -> ActiveLimits:
    t = LIMITS
    bgk = collision == "BGK"
    base = dict(
        max_lattice_velocity=t.max_lattice_velocity,
        max_density_variation=t.max_density_variation,
        tau_min=t.tau_min_bgk if bgk else t.tau_min_trt,
        tau_max=t.tau_max_bgk if bgk else t.tau_max_trt,
        min_dem_steps_per_contact=t.min_dem_steps_per_contact,
        min_cells_per_diameter=t.min_cells_per_diameter,
    )
    if overrides is not None:
        for key, value in overrides.model_dump().items():
            if value is not None:
                base[key] = float(value)
    return ActiveLimits(**base)
