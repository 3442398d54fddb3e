"""The settings grid of the accuracy workflow (config/accuracy.yaml), validated where it is read."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

__all__ = ["AccuracyConfig", "load_accuracy"]

Stencil = Literal["D3Q15", "D3Q19"]
Collision = Literal["BGK", "TRT"]
Precision = Literal["float32", "float64"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DragGrid(_Model):
    """Periodic simple-cubic array of fixed spheres (Zick & Homsy 1982)."""

    concentration: Literal[0.125, 0.216] = 0.125
    cells_per_diameter: list[float] = Field(default=[6, 8, 10], min_length=1)
    weighting: list[Literal["noble_torczynski", "paper"]] = ["noble_torczynski", "paper"]
    solid_fraction: list[Literal["overlap", "linear"]] = ["overlap", "linear"]
    precision: list[Precision] = ["float32", "float64"]
    collision: Collision = "TRT"
    tau: float = Field(0.8, gt=0.5, lt=3.0)
    viscous_times: float = Field(3.0, ge=1.0, description="run length in units of L^2 / nu")

    @field_validator("cells_per_diameter")
    @classmethod
    def _resolvable(cls, v):
        if min(v) < 3:
            raise ValueError(f"cells_per_diameter={v}: a sphere needs >= 3 cells across; use e.g. [6, 8, 10]")
        return v


class PermeabilityGrid(_Model):
    """Periodic random packing of fixed spheres, Darcy flow, against Kozeny-Carman."""

    spheres: int = Field(64, ge=8)
    porosity: float = Field(0.40, gt=0.3, lt=0.9)
    seed: int = 0
    cells_per_diameter: list[float] = Field(default=[6, 8], min_length=1)
    weighting: list[Literal["noble_torczynski", "paper"]] = ["noble_torczynski", "paper"]
    solid_fraction: Literal["overlap", "linear"] = "overlap"
    precision: Precision = "float32"
    collision: Collision = "TRT"
    tau: float = Field(0.6, gt=0.5, lt=3.0)
    steps: int = Field(800, ge=10)


class PoiseuilleGrid(_Model):
    """Body-force channel flow between half-way bounce-back walls."""

    resolution: list[int] = Field(default=[8, 16, 32], min_length=1)
    stencil: list[Stencil] = ["D3Q15", "D3Q19"]
    collision: list[Collision] = ["BGK", "TRT"]
    precision: list[Precision] = ["float64"]
    tau: float = Field(0.8, gt=0.5, lt=3.0)


class RestitutionGrid(_Model):
    """Head-on particle-wall impact with the target restitution (Schwager & Poeschel 2007)."""

    steps_per_contact: list[float] = Field(default=[10, 20, 50], min_length=1)
    restitution: float = Field(0.5, gt=0.0, lt=1.0)


class LbmStabilityGrid(_Model):
    """3-D Taylor-Green vortex on size^3, run for a fixed number of steps."""

    size: int = Field(32, ge=8)
    tau_minus_half: list[float] = [0.002, 0.005, 0.01, 0.03, 0.1]
    velocity: list[float] = [0.02, 0.05, 0.1, 0.2]
    collision: list[Collision] = ["BGK", "TRT"]
    steps: int = Field(1500, ge=10)

    @field_validator("tau_minus_half")
    @classmethod
    def _positive(cls, v):
        if min(v) <= 0:
            raise ValueError(f"tau_minus_half={v}: every value must be > 0 (tau > 1/2)")
        return v


class DemStabilityGrid(_Model):
    """Undamped frictionless particle gas under gravity: energy drift per step size."""

    steps_per_contact: list[float] = [1.5, 2, 3, 5, 10, 20, 50]
    contact_times: float = Field(400.0, gt=0, description="simulated time in contact times")


class PressureChannelGrid(_Model):
    """Channel of length x height cells between two pressure faces, walls across (TRT: exact walls)."""

    density_variation: list[float] = Field(default=[0.005, 0.01, 0.02, 0.04, 0.08, 0.16], min_length=2)
    reference_density_variation: float = Field(1e-4, gt=0, lt=1e-3)
    length: int = Field(64, ge=8)
    height: int = Field(8, ge=4)
    tau: float = Field(0.8, gt=0.5, lt=3.0)
    collision: Collision = "TRT"

    @field_validator("density_variation")
    @classmethod
    def _range(cls, v):
        if min(v) <= 0 or max(v) >= 0.5:
            raise ValueError(f"density_variation={v}: every value must be in (0, 0.5)")
        return v


class CoupledSubstepsGrid(_Model):
    """A sphere settling onto the floor of a closed box, the coupled solver at n DEM substeps."""

    substeps: list[int] = Field(default=[1, 2, 3, 5, 10], min_length=1)
    reference_substeps: int = Field(40, ge=2)
    diameter_m: float = Field(0.006, gt=0)
    particle_density_kg_m3: float = Field(1500.0, gt=1000.0)
    viscosity_m2_s: float = Field(1e-4, gt=0)
    kn_n_m: float = Field(2e3, gt=0)
    cells_per_diameter: float = Field(6, ge=3)
    tau: float = Field(0.8, gt=0.5, lt=3.0)
    drop_diameters: float = Field(1.5, gt=0.6, lt=2.4, description="release height of the centre, in d")
    duration_s: float = Field(0.25, gt=0)

    @field_validator("substeps")
    @classmethod
    def _positive(cls, v):
        if min(v) < 1:
            raise ValueError(f"substeps={v}: need at least 1 DEM step per LBM step")
        return v


class Criteria(_Model):
    """Thresholds that turn the measured map into the refusal limits (solver/limits_measured.json):
    floors below which a scene is refused, not accuracy targets (a scene asks for more with
    ``accuracy:``, the planner)."""

    drag_error: float = Field(0.20, gt=0, description="every setting's drag error at min_cells_per_diameter")
    restitution_error: float = Field(0.02, gt=0)
    dem_energy_error: float = Field(0.01, gt=0)
    darcy_error: float = Field(0.01, gt=0, description="Darcy velocity error at max_density_variation")


class AccuracyConfig(_Model):
    drag: DragGrid = DragGrid()
    permeability: PermeabilityGrid = PermeabilityGrid()
    poiseuille: PoiseuilleGrid = PoiseuilleGrid()
    restitution: RestitutionGrid = RestitutionGrid()
    stability_lbm: LbmStabilityGrid = LbmStabilityGrid()
    stability_dem: DemStabilityGrid = DemStabilityGrid()
    pressure_channel: PressureChannelGrid = PressureChannelGrid()
    coupled_substeps: CoupledSubstepsGrid = CoupledSubstepsGrid()
    criteria: Criteria = Criteria()


def load_accuracy(path: str | Path) -> AccuracyConfig:
    """Read and validate the accuracy grid; a bad field raises ValueError naming it."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    try:
        return AccuracyConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"{path}: invalid accuracy config:\n{exc}") from None
