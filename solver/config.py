"""Scene, packing and numerics configuration: pydantic v2 models, validated where they are read.

Every model forbids unknown keys (a typo is an error, never a silently ignored setting) and every
float is finite. Physical inputs carry their unit in the field name (``viscosity_m2_s``); lattice
quantities are dimensionless and say so in their description. A scene loads from YAML with
:func:`load_scene` and a resolved scene (with the derived numerics of :mod:`solver.units`) dumps back
with :func:`dump_yaml`.

Faces are named ``x_min, x_max, y_min, y_max, z_min, z_max``; each is ``periodic``, ``wall``
(no-slip, optionally moving) or ``pressure`` (an excess pressure in Pa, or an excess hydraulic head in
m: ``p = rho_f |g| head``). The fluid carries only the excess (non-hydrostatic) pressure; see
``docs/architecture.md`` (buoyancy: one treatment).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

__all__ = [
    "ConfigError",
    "Scene",
    "PackingConfig",
    "load_scene",
    "load_yaml",
    "dump_yaml",
    "format_validation_error",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = Annotated[tuple[Finite, Finite, Finite], Field(description="3-vector (x, y, z)")]
PositiveVec3 = tuple[Positive, Positive, Positive]

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


class ConfigError(ValueError):
    """A configuration that cannot be used; ``messages`` lists every problem found."""

    def __init__(self, messages: list[str]):
        self.messages = list(messages)
        super().__init__("\n".join(f"- {m}" for m in self.messages))


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False, validate_default=True)


# --------------------------------------------------------------------------------------------- faces
class PeriodicFace(Strict):
    kind: Literal["periodic"]


class WallFace(Strict):
    kind: Literal["wall"]
    velocity_m_s: Vec3 = Field((0.0, 0.0, 0.0), description="tangential wall velocity (moving wall)")


class PressureRamp(Strict):
    """A linear change of a pressure face's value: held at the face's ``pressure_pa`` / ``head_m`` until
    ``start_s``, linear to ``to_pressure_pa`` / ``to_head_m`` at ``end_s``, held there after (e.g. a slow
    rise of the hydraulic gradient through its critical value: the stress path of one bed)."""

    start_s: NonNegative = Field(0.0, description="time the ramp starts, s")
    end_s: Positive = Field(description="time the ramp reaches its end value, s")
    to_pressure_pa: Finite | None = Field(None, description="excess pressure at end_s, Pa")
    to_head_m: Finite | None = Field(None, description="excess hydraulic head at end_s, m")

    @model_validator(mode="after")
    def _valid(self) -> PressureRamp:
        if (self.to_pressure_pa is None) == (self.to_head_m is None):
            raise ValueError("a ramp needs exactly one of to_pressure_pa or to_head_m")
        if self.end_s <= self.start_s:
            raise ValueError(f"ramp end_s = {self.end_s} s is not after start_s = {self.start_s} s; "
                             "set end_s > start_s")
        return self


class PressureFace(Strict):
    kind: Literal["pressure"]
    pressure_pa: Finite | None = Field(None, description="excess (non-hydrostatic) pressure, Pa, held on the "
                                       "outermost cell centres, dx/2 inside the face (solver/lbm/faces.py)")
    head_m: Finite | None = Field(None, description="excess hydraulic head, m (p = rho_f |g| head)")
    ramp: PressureRamp | None = Field(None, description="optional linear change of the value over time")

    @model_validator(mode="after")
    def _one_of(self) -> PressureFace:
        if (self.pressure_pa is None) == (self.head_m is None):
            raise ValueError("a pressure face needs exactly one of pressure_pa or head_m")
        if self.ramp is not None and (self.ramp.to_head_m is None) != (self.head_m is None):
            head = self.head_m is not None
            have, need = ("head_m", "to_head_m") if head else ("pressure_pa", "to_pressure_pa")
            raise ValueError(f"the face gives {have}, so its ramp must give {need} (the same quantity)")
        return self

    def value_at(self, t: float, rho_f: float, g: float) -> float:
        """Excess pressure [Pa] at time ``t`` [s] (``p = rho_f g head`` for a head)."""
        p0 = self.pressure_pa if self.pressure_pa is not None else rho_f * g * self.head_m
        r = self.ramp
        if r is None or t <= r.start_s:
            return float(p0)
        p1 = r.to_pressure_pa if r.to_pressure_pa is not None else rho_f * g * r.to_head_m
        w = min(1.0, (t - r.start_s) / (r.end_s - r.start_s))
        return float(p0 + w * (p1 - p0))


Face = Annotated[PeriodicFace | WallFace | PressureFace, Field(discriminator="kind")]


class Faces(Strict):
    x_min: Face
    x_max: Face
    y_min: Face
    y_max: Face
    z_min: Face
    z_max: Face

    @model_validator(mode="after")
    def _periodic_pairs(self) -> Faces:
        for axis in "xyz":
            lo, hi = getattr(self, f"{axis}_min"), getattr(self, f"{axis}_max")
            if (lo.kind == "periodic") != (hi.kind == "periodic"):
                raise ValueError(
                    f"{axis}_min is {lo.kind!r} but {axis}_max is {hi.kind!r}: a periodic face needs a "
                    f"periodic opposite face; set both {axis}_min and {axis}_max to kind: periodic, "
                    "or neither"
                )
        return self

    def periodic(self) -> tuple[bool, bool, bool]:
        return tuple(getattr(self, f"{a}_min").kind == "periodic" for a in "xyz")  # type: ignore[return-value]

    def items(self) -> list[tuple[str, Any]]:
        return [(name, getattr(self, name)) for name in FACES]


class Domain(Strict):
    size_m: PositiveVec3 = Field(description="box edge lengths (m); the box spans [0, size]")
    faces: Faces
    particle_box_lo_m: Vec3 | None = Field(
        None, description="lower corner of the DEM box (default: the domain's); e.g. a perforated "
        "support plate a few cells above a bottom pressure face"
    )
    particle_box_hi_m: Vec3 | None = Field(
        None, description="upper corner of the DEM box (default: the domain's)"
    )

    def particle_box(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        lo = self.particle_box_lo_m or (0.0, 0.0, 0.0)
        hi = self.particle_box_hi_m or self.size_m
        return tuple(lo), tuple(hi)  # type: ignore[return-value]

    @model_validator(mode="after")
    def _particle_box_inside(self) -> Domain:
        lo, hi = self.particle_box()
        periodic = self.faces.periodic()
        for k, axis in enumerate("xyz"):
            if periodic[k] and (lo[k] != 0.0 or hi[k] != self.size_m[k]):
                raise ValueError(
                    f"particle_box on periodic axis {axis} must span the domain [0, {self.size_m[k]}]; "
                    f"remove particle_box_lo_m/hi_m[{axis}] or make {axis} non-periodic"
                )
            if not (0.0 <= lo[k] < hi[k] <= self.size_m[k]):
                raise ValueError(
                    f"particle box [{lo[k]}, {hi[k]}] on {axis} is not inside the domain "
                    f"[0, {self.size_m[k]}]; fix particle_box_lo_m / particle_box_hi_m"
                )
        return self


# --------------------------------------------------------------------------------------------- fluid
class Fluid(Strict):
    density_kg_m3: Positive
    viscosity_m2_s: Positive = Field(description="kinematic viscosity of the real fluid, m^2/s")
    body_acceleration_m_s2: Vec3 = Field(
        (0.0, 0.0, 0.0), description="uniform body force per unit mass on the fluid (e.g. a driving force)"
    )


# ----------------------------------------------------------------------------------------- particles
class Sphere(Strict):
    centre_m: Vec3
    diameter_m: Positive
    density_kg_m3: Positive
    velocity_m_s: Vec3 = (0.0, 0.0, 0.0)
    angular_velocity_rad_s: Vec3 = (0.0, 0.0, 0.0)
    fixed: bool = False


class Particles(Strict):
    """Exactly one source: an explicit list, a packing file, or a packing made on demand."""

    spheres: list[Sphere] | None = None
    packing_file: str | None = Field(None, description="packing netCDF from `python -m solver pack`")
    pack: PackingConfig | None = Field(None, description="pack this bed first (cached beside the output)")

    @model_validator(mode="after")
    def _one_source(self) -> Particles:
        given = [k for k in ("spheres", "packing_file", "pack") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of spheres, packing_file or pack (got {', '.join(given) or 'none'})"
            )
        return self


class ContactLaw(Strict):
    """Linear spring–dashpot with Coulomb-capped tangential spring, MISSION eqs. 1–4."""

    kn_n_m: Positive = Field(description="normal stiffness kn (N/m), eq. 1")
    kt_n_m: Positive = Field(description="tangential stiffness kt (N/m), eq. 2")
    restitution: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] | None = Field(
        None, description="normal restitution coefficient; sets the dashpot cn (eq. 3)"
    )
    damping_n_s_m: NonNegative | None = Field(None, description="normal dashpot cn (N s/m), eq. 3")
    friction: NonNegative = Field(description="Coulomb friction coefficient f, eq. 4")

    @model_validator(mode="after")
    def _one_damping(self) -> ContactLaw:
        if (self.restitution is None) == (self.damping_n_s_m is None):
            raise ValueError("give exactly one of restitution or damping_n_s_m")
        return self


class Contact(Strict):
    particle_particle: ContactLaw
    particle_wall: ContactLaw


# ----------------------------------------------------------------------------------------- numerics
class Limits(Strict):
    """Overrides of the refusal limits in :mod:`solver.limits` (None = the table's value)."""

    max_lattice_velocity: Positive | None = None
    max_density_variation: Positive | None = None
    tau_min: Positive | None = None
    tau_max: Positive | None = None
    min_dem_steps_per_contact: Positive | None = None
    min_cells_per_diameter: Positive | None = None


class Numerics(Strict):
    cells_per_diameter: Positive | None = Field(None, description="lattice cells per (smallest) diameter")
    dx_m: Positive | None = Field(None, description="lattice spacing (m)")
    stencil: Literal["D3Q15", "D3Q19"] = "D3Q19"
    collision: Literal["BGK", "TRT"] = "TRT"
    trt_magic: Positive = Field(3.0 / 16.0, description="TRT magic parameter Lambda (lattice)")
    precision: Literal["float32", "float64"] = "float32"
    psm_weighting: Literal["noble_torczynski", "paper"] = "noble_torczynski"
    solid_fraction: Literal["overlap", "linear"] = "overlap"
    dt_s: Positive | None = Field(None, description="explicit LBM time step (s)")
    tau: Annotated[float, Field(gt=0.5, allow_inf_nan=False)] | None = Field(
        None, description="explicit BGK relaxation time (lattice); sets dt from the viscosity"
    )
    viscosity_scaling: Literal["none", "to_tau"] = Field(
        "none",
        description="'to_tau': raise the simulated viscosity so that tau >= tau_target (reported as "
        "viscosity_scale_factor); 'none': refuse a scene whose tau is too close to 1/2",
    )
    tau_target: Annotated[float, Field(gt=0.5, allow_inf_nan=False)] = 0.6
    velocity_scale_m_s: Positive | None = Field(
        None, description="largest expected fluid speed (m/s); estimated from the scene when omitted"
    )
    hydrodynamic_radius_offset_cells: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)] = Field(
        0.0, description="hydrodynamic radius = radius + offset (lattice cells) in the solid-fraction map; "
        "0 = none. A calibration (Ladd 1994): calibrate at one point, report the rest as prediction"
    )
    dem_steps_per_contact: Positive = Field(20.0, description="DEM steps per linear-spring contact time")
    force_averaging: bool = Field(False, description="average hydrodynamic force over two LBM steps")
    remap_displacement_cells: Annotated[float, Field(ge=0, le=0.1, allow_inf_nan=False)] = Field(
        0.0, description="re-map phi only once some particle has moved more than this (lattice cells) "
        "since the last map; u_s is refreshed every step. 0 = map every step. phi then lags the "
        "particles by at most this distance (solver/coupling/step.py)"
    )
    limits: Limits = Limits()

    @model_validator(mode="after")
    def _resolution(self) -> Numerics:
        if (self.cells_per_diameter is None) == (self.dx_m is None):
            raise ValueError("give exactly one of cells_per_diameter or dx_m")
        if self.dt_s is not None and self.tau is not None:
            raise ValueError("give at most one of dt_s or tau (the other follows from the viscosity)")
        return self


class Accuracy(Strict):
    """Accuracy targets instead of explicit numerics: the planner (analysis.accuracy.plan) fills the
    numerics with the cheapest setting measured to meet them (table: solver/limits_measured.json)."""

    drag_error: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] | None = Field(
        None, description="relative drag error (Zick & Homsy periodic array): sets resolution, PSM "
        "weighting, solid fraction estimate, precision, collision")
    restitution_error: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] | None = Field(
        None, description="relative restitution error of a contact: sets numerics.dem_steps_per_contact")

    def targets(self) -> dict[str, float]:
        return {k: v for k, v in self.model_dump().items() if v is not None}


class Run(Strict):
    duration_s: Positive
    output_interval_s: Positive

    @model_validator(mode="after")
    def _interval(self) -> Run:
        if self.output_interval_s > self.duration_s:
            raise ValueError(
                f"output_interval_s = {self.output_interval_s} s exceeds duration_s = {self.duration_s} s; "
                "lower output_interval_s"
            )
        return self


class Scene(Strict):
    """A runnable scene: domain, fluid, gravity, particles, contact law, numerics, run length."""

    name: str = Field(min_length=1)
    description: str = ""
    domain: Domain
    fluid: Fluid
    gravity_m_s2: Vec3
    particles: Particles
    contact: Contact
    numerics: Numerics
    accuracy: Accuracy | None = Field(None, description="accuracy targets; the planner sets the numerics")
    run: Run
    solve_fluid: bool = Field(True, description="false: DEM only with buoyancy-reduced gravity (no LBM)")

    @model_validator(mode="after")
    def _ramps_inside_run(self) -> Scene:
        for name, face in self.domain.faces.items():
            ramp = getattr(face, "ramp", None)
            if ramp is not None and ramp.end_s > self.run.duration_s * (1 + 1e-9):
                raise ValueError(
                    f"domain.faces.{name}.ramp.end_s = {ramp.end_s} s is after the end of the run "
                    f"(run.duration_s = {self.run.duration_s} s): the ramp would never reach its end value; "
                    "lengthen run.duration_s or end the ramp earlier"
                )
            if ramp is not None and not self.solve_fluid:
                raise ValueError(f"domain.faces.{name}.ramp: a DEM-only scene (solve_fluid: false) has no "
                                 "fluid to drive; remove the ramp or set solve_fluid: true")
        return self


# ------------------------------------------------------------------------------------------ packing
class PackingConfig(Strict):
    """Gravity deposition of spheres in a box, no fluid solve (buoyancy-reduced gravity)."""

    n_particles: Annotated[int, Field(gt=0, le=1_000_000)]
    diameter_m: Positive
    diameter_spread: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = Field(
        0.0, description="relative half-width of a uniform diameter distribution (0 = monodisperse)"
    )
    particle_density_kg_m3: Positive
    fluid_density_kg_m3: NonNegative
    box_m: PositiveVec3 = Field(description="box (x, y, z) edge lengths; z is the insertion height")
    periodic_xy: bool = False
    gravity_m_s2: Vec3 = (0.0, 0.0, -9.81)
    contact: Contact
    seed: Annotated[int, Field(ge=0)] = 0
    ke_per_particle_threshold_j: Positive = 1e-9
    max_speed_threshold_m_s: Positive = 1e-3
    max_time_s: Positive = 10.0
    dem_steps_per_contact: Positive = 20.0

    @model_validator(mode="after")
    def _fits(self) -> PackingConfig:
        d_max = self.diameter_m * (1 + self.diameter_spread)
        for axis, length in zip("xyz", self.box_m, strict=True):
            if length < 2 * d_max:
                raise ValueError(
                    f"box_m[{axis}] = {length} m is below two largest diameters ({2 * d_max:g} m); "
                    f"enlarge box_m[{axis}] or lower diameter_m"
                )
        solid = self.n_particles * math.pi / 6 * self.diameter_m**3
        box = self.box_m[0] * self.box_m[1] * self.box_m[2]
        if solid > 0.4 * box:
            raise ValueError(
                f"n_particles = {self.n_particles} spheres of {self.diameter_m} m fill {solid / box:.0%} of "
                f"the box, above the 40% that random insertion can place; raise box_m[z] to ≥ "
                f"{solid / 0.4 / (self.box_m[0] * self.box_m[1]):.3g} m or lower n_particles"
            )
        return self


Particles.model_rebuild()
Scene.model_rebuild()


# ---------------------------------------------------------------------------------------------- io
# the fix for pydantic's generic errors, by error type (ctx: pydantic's context of the error)
_FIXES = {
    "greater_than": lambda c: f"use a value > {c['gt']}",
    "greater_than_equal": lambda c: f"use a value >= {c['ge']}",
    "less_than": lambda c: f"use a value < {c['lt']}",
    "less_than_equal": lambda c: f"use a value <= {c['le']}",
    "float_parsing": lambda c: "give a number (e.g. 0.5)",
    "float_type": lambda c: "give a number (e.g. 0.5)",
    "int_parsing": lambda c: "give a whole number (e.g. 3)",
    "int_type": lambda c: "give a whole number (e.g. 3)",
    "int_from_float": lambda c: "give a whole number (e.g. 3)",
    "finite_number": lambda c: "give a finite number",
    "bool_parsing": lambda c: "give true or false",
    "bool_type": lambda c: "give true or false",
    "list_type": lambda c: "give a list, e.g. [a, b]",
    "too_short": lambda c: f"give at least {c['min_length']} item(s)",
    "too_long": lambda c: f"give at most {c['max_length']} item(s)",
    "string_type": lambda c: "give a text value",
}


def _fix(e: dict) -> str:
    make = _FIXES.get(e["type"])
    try:
        return f"; {make(e.get('ctx', {}))}" if make is not None else ""
    except KeyError:  # a context pydantic did not give
        return ""


def format_validation_error(err: ValidationError, source: str = "") -> list[str]:
    """One readable line per problem: where (dotted field path), the value, what is wrong and, for
    pydantic's generic errors (a range, a type), the fix."""
    lines = []
    for e in err.errors(include_url=False):
        loc = ".".join(str(p) for p in e["loc"] if not str(p).startswith("function-after"))
        loc = loc.replace(".periodic.", ".").replace(".wall.", ".").replace(".pressure.", ".")
        loc = loc or "(top level)"
        value = e.get("input")
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "missing" and e["loc"] and isinstance(e["loc"][-1], int):  # a short tuple
            parent = ".".join(str(p) for p in e["loc"][:-1])
            lines.append(f"{source}{parent}: too few values (item {e['loc'][-1]} is missing); give all "
                         "of them")
        elif e["type"] == "missing":
            lines.append(f"{source}{loc}: required field is missing; add it")
        elif e["type"] == "extra_forbidden":
            lines.append(f"{source}{loc}: unknown key (value {value!r}); remove it or fix its spelling")
        elif isinstance(value, dict):
            lines.append(f"{source}{loc}: {msg}")
        else:
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"{source}{loc} = {shown}: {msg}{_fix(e)}")
    return lines


def load_yaml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError([f"cannot read {path}: {exc.strerror}"]) from None
    except UnicodeDecodeError:
        from solver.io.netcdf import NETCDF_MAGIC

        netcdf = path.read_bytes()[:4] in NETCDF_MAGIC
        kind = " (a netCDF file: open it with xarray.open_dataset)" if netcdf else ""
        raise ConfigError([f"{path} is not a text file{kind}: give a YAML scene or config"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError([f"{path}: not valid YAML: {exc}"]) from None
    if not isinstance(data, dict):
        raise ConfigError([f"{path}: expected a mapping at the top level, got {type(data).__name__}"])
    return data


def validate(model: type[BaseModel], data: Any, source: str = "") -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene YAML; relative packing paths resolve against the file's folder."""
    data = load_yaml(path)
    if isinstance(data.get("accuracy"), dict):  # targets instead of numerics: the planner fills them
        from analysis.accuracy.plan import apply_accuracy

        data = apply_accuracy(data)
    scene = validate(Scene, data)
    pf = scene.particles.packing_file
    if pf is not None and not Path(pf).is_absolute():
        candidate = Path(path).parent / pf
        if candidate.exists() or not Path(pf).exists():
            scene.particles.packing_file = str(candidate)
    return scene


def dump_yaml(data: BaseModel | dict[str, Any]) -> str:
    if isinstance(data, BaseModel):
        data = data.model_dump(mode="json")
    return yaml.safe_dump(data, sort_keys=False)
