"""The sand-boiling sweep configuration (``config/config.yaml``) and the seepage scene it implies.

One packing is made once and reused by every gradient. For each hydraulic gradient ``i`` the seepage
scene is a column: a bottom pressure face at ``z = 0``, a perforated support plate (the DEM floor)
``plate_gap_cells`` above it, the packed bed on the plate, ``headroom_diameters`` of clear fluid above
the bed and a top pressure face. Lateral faces are periodic (no wall friction: the Janssen effect is a
wall effect the study does not need) or walls. The imposed excess head difference is
``dh = i * H_bed``: the clear fluid above and below the bed carries a uniform flow with no pressure drop
(no gravity acts on the fluid, see docs/architecture.md), so the drop falls across the bed; the
gradient actually measured across the bed is recorded by the run and analysed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from solver.config import (
    Accuracy,
    ConfigError,
    Contact,
    Numerics,
    PackingConfig,
    Positive,
    Scene,
    Strict,
    validate,
)

__all__ = ["SweepConfig", "gradient_id", "load_sweep", "ramp_scene", "seep_scene"]


def gradient_id(i: float) -> str:
    """Canonical run ID of a gradient: three decimals, e.g. ``0.950``."""
    return f"{i:.3f}"


GRADIENT_ID_REGEX = r"\d+\.\d{3}"


class ColumnFluid(Strict):
    density_kg_m3: Positive
    viscosity_m2_s: Positive


class Column(Strict):
    lateral: Literal["periodic", "wall"] = "periodic"
    plate_gap_cells: Annotated[int, Field(ge=1, le=50)] = 2
    headroom_diameters: Positive = 3.0
    fluid: ColumnFluid
    contact: Contact
    numerics: Numerics
    accuracy: Accuracy | None = Field(None, description="accuracy targets; the planner sets the numerics")
    duration_s: Positive
    output_interval_s: Positive


class Analysis(Strict):
    layers: Annotated[int, Field(ge=1, le=50)] = 5
    profile_time_s: Positive | None = Field(
        None, description="time of the stress-vs-depth profile (default: the last output)"
    )


class Ramp(Strict):
    """One more seepage run on the same bed whose gradient rises linearly in time: held at
    ``gradient_from`` for ``start_s``, linear to ``gradient_to`` over ``ramp_s``, held for ``hold_s``.
    Its stress path (layer stresses, measured gradient, bed height against the imposed gradient) shows
    how the contact-supported bed loses its support, in one run (``results/ramp.nc``)."""

    gradient_from: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.0
    gradient_to: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)]
    start_s: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    ramp_s: Positive
    hold_s: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0

    @model_validator(mode="after")
    def _rises(self) -> Ramp:
        if self.gradient_to <= self.gradient_from:
            raise ValueError(
                f"ramp.gradient_to = {self.gradient_to} is not above ramp.gradient_from = "
                f"{self.gradient_from}; a ramp rises: set gradient_to > gradient_from"
            )
        return self

    @property
    def duration_s(self) -> float:
        return self.start_s + self.ramp_s + self.hold_s

    def gradient_at(self, t):
        """The imposed gradient at time(s) ``t`` [s]."""
        import numpy as np

        w = np.clip((np.asarray(t, dtype=float) - self.start_s) / self.ramp_s, 0.0, 1.0)
        return self.gradient_from + w * (self.gradient_to - self.gradient_from)


class Threads(Strict):
    pack: Annotated[int, Field(ge=1, le=256)] = 2
    seep: Annotated[int, Field(ge=1, le=256)] = 1


class SweepConfig(Strict):
    study: str = "sand_boiling"
    output_dir: str = Field("results", description="folder for every product of the sweep")
    gradients: list[Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)]] = Field(min_length=1)
    packing: PackingConfig
    column: Column
    ramp: Ramp | None = Field(None, description="optional: one run whose gradient rises linearly in time")
    analysis: Analysis = Analysis()
    threads: Threads = Threads()

    def largest_gradient(self) -> float:
        """The largest gradient any run of the sweep imposes (its time step is every run's)."""
        return max([*self.gradients, *([self.ramp.gradient_to] if self.ramp is not None else [])])

    def estimated_bed_height_m(self) -> float:
        """The bed's depth before it is packed: the grains' volume at porosity 0.4 over the box's floor."""
        pk = self.packing
        return pk.n_particles * math.pi / 6 * pk.diameter_m**3 / (0.6 * pk.box_m[0] * pk.box_m[1])

    def estimated_scene(self) -> Scene:
        """The seep scene of the largest gradient on the estimated bed (:meth:`estimated_bed_height_m`,
        the packing config in place of a packing file): the scene whose numerics (time step, tau, Mach,
        drho/rho) every run of the sweep shares, as far as it is known before the pack. The config check
        derives them from it (``python -m solver check SWEEP.yaml`` prints them)."""
        return _seep_scene(self, self.largest_gradient(), None, self.estimated_bed_height_m(),
                           self.column.numerics)

    @model_validator(mode="after")
    def _check(self) -> SweepConfig:
        ids = [gradient_id(g) for g in self.gradients]
        dup = sorted({x for x in ids if ids.count(x) > 1})
        if dup:
            raise ValueError(
                f"gradients {dup} appear more than once at the run-ID precision of three decimals; "
                "remove the duplicates"
            )
        if self.column.output_interval_s > self.column.duration_s:
            raise ValueError(
                f"column.output_interval_s = {self.column.output_interval_s} s exceeds column.duration_s "
                f"= {self.column.duration_s} s; lower output_interval_s"
            )
        t = self.analysis.profile_time_s
        if t is not None and t > self.column.duration_s:
            raise ValueError(
                f"analysis.profile_time_s = {t} s is after the end of the run (column.duration_s = "
                f"{self.column.duration_s} s); lower it or lengthen the run"
            )
        if self.ramp is not None and self.column.output_interval_s > self.ramp.duration_s:
            raise ValueError(
                f"column.output_interval_s = {self.column.output_interval_s} s exceeds the ramp run's "
                f"length start_s + ramp_s + hold_s = {self.ramp.duration_s} s; lengthen the ramp"
            )
        # each stress layer must hold particle centres (analysis.stress refuses an empty one, but only
        # after the pack and every seep run): the bed's depth at porosity ~0.4, at least half a grain
        # per layer
        pk, n_layers = self.packing, self.analysis.layers
        area = pk.box_m[0] * pk.box_m[1]
        grain = math.pi / 6 * pk.diameter_m**3
        depth = self.estimated_bed_height_m()
        if depth < 0.5 * n_layers * pk.diameter_m:
            need = math.ceil(0.5 * n_layers * pk.diameter_m * 0.6 * area / grain)
            raise ValueError(
                f"packing.n_particles = {pk.n_particles} spheres of {pk.diameter_m} m in a {pk.box_m[0]} x "
                f"{pk.box_m[1]} m box make a bed ~{depth:.3g} m deep ({depth / pk.diameter_m:.2g} diameters "
                f"at porosity ~0.4), too thin for analysis.layers = {n_layers} (half a diameter per layer "
                f"at least); use n_particles >= {need}, a smaller box or fewer layers"
            )
        if self.column.lateral == "periodic" and not self.packing.periodic_xy:
            raise ValueError(
                "column.lateral is periodic but packing.periodic_xy is false: the bed would have wall "
                "gaps at periodic faces; set packing.periodic_xy: true"
            )
        self._check_numerics()
        return self

    def _check_numerics(self) -> None:
        """The units module's limits (resolution, tau, Mach, drho/rho, DEM steps: solver/units.py) on the
        seep scene of the largest gradient, now rather than after the warmup and the pack. The bed
        height is the estimate at porosity 0.4; the real bed, a little looser and so taller, carries a
        larger head and asks a little more of drho/rho, so the scene rule checks the real one again."""
        from solver.units import derive_numerics

        i_max, bed_height_m = self.largest_gradient(), self.estimated_bed_height_m()
        try:
            derive_numerics(self.estimated_scene())
        except ConfigError as exc:
            raise ValueError(
                f"the seep scene for the largest gradient i = {i_max} (bed height estimated at "
                f"{bed_height_m:.3g} m) breaks the numerics limits:\n"
                + "\n".join(f"  {m}" for m in exc.messages)
            ) from None


def load_sweep(data: dict[str, Any], source: str = "") -> SweepConfig:
    col = data.get("column") if isinstance(data, dict) else None
    if isinstance(col, dict) and isinstance(col.get("accuracy"), dict):  # the planner sets the numerics
        from analysis.accuracy.plan import apply_accuracy

        data = {**data, "column": apply_accuracy(col, where=f"{source}column.")}
    return validate(SweepConfig, data, source)


def column_geometry(cfg: SweepConfig, bed_height_m: float, dx_m: float) -> dict[str, float]:
    """Heights of the plate, the bed top and the domain, rounded to whole cells."""
    plate = cfg.column.plate_gap_cells * dx_m
    top = plate + bed_height_m + cfg.column.headroom_diameters * cfg.packing.diameter_m
    nz = math.ceil(top / dx_m - 1e-9)
    return {"plate_m": plate, "bed_top_m": plate + bed_height_m, "height_m": nz * dx_m}


def seep_scene(cfg: SweepConfig, gradient: float, packing_file: str | Path, bed_height_m: float) -> Scene:
    """The seepage scene for one gradient: head difference ``i * H_bed`` across the column.

    Every gradient of a sweep runs with the same time step and simulated viscosity, so that the runs
    differ only in the gradient: unless the config pins ``dt_s`` or ``tau``, the step is the one the
    units module derives for the largest gradient (the most demanding ``drho/rho``).
    """
    nm = _sweep_numerics(cfg, packing_file, bed_height_m)
    return _seep_scene(cfg, gradient, packing_file, bed_height_m, nm)


def ramp_scene(cfg: SweepConfig, packing_file: str | Path, bed_height_m: float) -> Scene:
    """The ramp run: the seepage scene at ``ramp.gradient_from`` whose bottom head rises linearly to
    ``ramp.gradient_to * H_bed`` between ``start_s`` and ``start_s + ramp_s``, run for
    ``start_s + ramp_s + hold_s``; same time step and viscosity as every run of the sweep."""
    r = cfg.ramp
    if r is None:
        raise ConfigError(["ramp: the sweep config has no ramp section; add one (README, 'The ramp run')"])
    nm = _sweep_numerics(cfg, packing_file, bed_height_m)
    base = _seep_scene(cfg, r.gradient_from, packing_file, bed_height_m, nm).model_dump(mode="json")
    base["name"] = f"{cfg.study}_ramp"
    base["description"] = (f"upward seepage with the gradient across the bed rising linearly from "
                           f"i = {r.gradient_from} to {r.gradient_to} between t = {r.start_s} s and "
                           f"{r.start_s + r.ramp_s} s (held {r.hold_s} s after)")
    base["domain"]["faces"]["z_min"]["ramp"] = {
        "start_s": r.start_s, "end_s": r.start_s + r.ramp_s, "to_head_m": r.gradient_to * bed_height_m,
    }
    base["run"]["duration_s"] = r.duration_s
    return validate(Scene, base, source="ramp scene: ")


def _sweep_numerics(cfg: SweepConfig, packing_file, bed_height_m: float) -> Numerics:
    """The column numerics with the time step every run shares: unless the config pins ``dt_s`` or
    ``tau``, the one the units module derives for the largest gradient (the most demanding drho/rho)."""
    from solver.units import derive_numerics

    nm = cfg.column.numerics
    if nm.dt_s is None and nm.tau is None:
        i_max = cfg.largest_gradient()
        worst = _seep_scene(cfg, i_max, packing_file, bed_height_m, nm)
        try:
            dt = derive_numerics(worst).dt_s
        except ConfigError as exc:
            raise ConfigError([f"seep scene for the largest gradient i = {i_max}: {m}"
                               for m in exc.messages]) from None
        nm = nm.model_copy(update={"dt_s": dt})
    return nm


def _seep_scene(cfg: SweepConfig, gradient: float, packing_file, bed_height_m: float, nm: Numerics) -> Scene:
    col = cfg.column
    if nm.cells_per_diameter is not None:
        dx = cfg.packing.diameter_m * (1 - cfg.packing.diameter_spread) / nm.cells_per_diameter
    else:
        dx = nm.dx_m
    lx, ly = cfg.packing.box_m[0], cfg.packing.box_m[1]
    for axis, length in (("x", lx), ("y", ly)):
        n = length / dx
        if abs(n - round(n)) > 1e-6 * n:
            raise ConfigError([
                f"packing.box_m[{axis}] = {length} m is not a whole number of lattice cells of dx = "
                f"{dx:.4g} m; use {math.floor(n) * dx:.6g} or {math.ceil(n) * dx:.6g} m"
            ])
    geo = column_geometry(cfg, bed_height_m, dx)
    lateral = {"kind": "periodic"} if col.lateral == "periodic" else {"kind": "wall"}
    scene = {
        "name": f"{cfg.study}_i{gradient_id(gradient)}",
        "description": f"upward seepage at hydraulic gradient i = {gradient} across the bed",
        "domain": {
            "size_m": [lx, ly, geo["height_m"]],
            "faces": {
                "x_min": lateral, "x_max": lateral, "y_min": lateral, "y_max": lateral,
                "z_min": {"kind": "pressure", "head_m": gradient * bed_height_m},
                "z_max": {"kind": "pressure", "head_m": 0.0},
            },
            "particle_box_lo_m": [0.0, 0.0, geo["plate_m"]],
            "particle_box_hi_m": [lx, ly, geo["height_m"] - dx],
        },
        "fluid": col.fluid.model_dump(),
        "gravity_m_s2": list(cfg.packing.gravity_m_s2),
        # no packing file yet (the config check before the pack): the packing config itself
        "particles": ({"packing_file": str(packing_file)} if packing_file is not None
                      else {"pack": cfg.packing.model_dump(mode="json")}),
        "contact": col.contact.model_dump(),
        "numerics": nm.model_dump(),
        "run": {"duration_s": col.duration_s, "output_interval_s": col.output_interval_s},
    }
    return validate(Scene, scene, source=f"seep scene for i = {gradient}: ")


def write_if_changed(path: str | Path, text: str) -> Path:
    """Write ``text`` only if it differs, so Snakemake's mtime triggers fire on real changes only."""
    import os
    import tempfile

    path = Path(path)
    if path.exists() and path.read_text() == text:
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the resolved configs are for collaborators too
    os.replace(tmp, path)
    return path


def resolved_parts(cfg: SweepConfig) -> dict[str, dict[str, Any]]:
    """The pieces of the config each rule depends on (a change reruns only what depends on it)."""
    return {
        "packing": {"pack": cfg.packing.model_dump(mode="json")},
        "column": {
            "study": cfg.study,
            "packing": cfg.packing.model_dump(mode="json"),
            "column": cfg.column.model_dump(mode="json"),
            # the time step of every run is derived for the largest gradient of the sweep
            "gradients": [cfg.largest_gradient()],
            "threads": cfg.threads.model_dump(),
        },
        **({"ramp": {"ramp": cfg.ramp.model_dump(mode="json")}} if cfg.ramp is not None else {}),
    }


def _main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    import xarray as xr
    import yaml

    from solver.config import dump_yaml

    ap = argparse.ArgumentParser(prog="python -m solver.sweep")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sc = sub.add_parser("scene", help="write the seepage scene of one gradient")
    sc.add_argument("--column", required=True, help="resolved column YAML (written by the Snakefile)")
    sc.add_argument("--gradient", required=True, type=float)
    sc.add_argument("--packing", required=True)
    sc.add_argument("--out", required=True)
    rp = sub.add_parser("ramp-scene", help="write the scene of the ramp run")
    rp.add_argument("--column", required=True, help="resolved column YAML (written by the Snakefile)")
    rp.add_argument("--ramp", required=True, help="resolved ramp YAML (written by the Snakefile)")
    rp.add_argument("--packing", required=True)
    rp.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    try:
        data = yaml.safe_load(Path(args.column).read_text())
        if args.cmd == "scene":
            data["gradients"] = sorted({*data["gradients"], args.gradient})
        else:
            data["ramp"] = yaml.safe_load(Path(args.ramp).read_text())["ramp"]
        cfg = load_sweep(data, source=f"{args.column}: ")
        with xr.open_dataset(args.packing) as ds:
            bed = float(ds.attrs["bed_height_m"])
        if args.cmd == "scene":
            scene = seep_scene(cfg, args.gradient, Path(args.packing).resolve(), bed)
        else:
            scene = ramp_scene(cfg, Path(args.packing).resolve(), bed)
        from solver.units import derive_numerics

        derive_numerics(scene)
    except ConfigError as exc:
        print(f"error: sweep scene: invalid input:\n{exc}", file=sys.stderr)
        return 2
    write_if_changed(args.out, dump_yaml(scene))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
