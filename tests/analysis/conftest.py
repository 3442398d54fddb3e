"""Synthetic run files that follow docs/architecture.md "Run file" exactly, with hand-computable answers.

The bed is a simple-cubic stack of ``m x m`` columns of ``n`` touching spheres (diameter ``d``) on the
floor ``z = 0``, in static equilibrium under buoyancy-reduced gravity: the contact between levels ``k``
and ``k+1`` carries the buoyant weight of the ``n - k - 1`` spheres above it, the floor carries ``n``
weights. Optionally every horizontal x-neighbour pair is squeezed by a force ``P`` (across the periodic
seam, or against the side walls when x is walled), and optionally a lid (the z+ wall, at the top of
the stack) pushes every column down with a force ``L``, which every contact below it then carries too.
The excess pressure is linear, ``p(z) = i rho_f g (H - z)``, so the measured gradient is ``i`` exactly,
and each sphere carries the matching seepage force ``i rho_f g d^3`` upward (its share ``d^3`` of the
bed volume, Terzaghi's seepage force ``i gamma_w`` per unit volume).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import xarray as xr

from solver.io.netcdf import write_netcdf_atomic

FACE_X_MINUS, FACE_X_PLUS, FACE_Z_MINUS, FACE_Z_PLUS = 0, 1, 4, 5


@dataclass
class SCRun:
    ds: xr.Dataset
    m: int
    n: int
    d: float
    weight: float          # buoyant weight of one sphere [N]
    load: np.ndarray       # per-time factor on the vertical contact forces
    lateral_force: float   # P [N]
    gradient: np.ndarray   # per-time imposed (= measured) gradient
    darcy: np.ndarray      # per-time superficial velocity inside the bed [m/s]


def make_sc_run(
    m: int = 4,
    n: int = 10,
    d: float = 0.01,
    rho_s: float = 2700.0,
    rho_f: float = 1000.0,
    g: float = 9.81,
    load=(1.0, 0.5, 0.0),
    gradient=(0.0, 0.5, 1.0),
    darcy=(0.0, 1e-3, 2e-3),
    lateral_force: float = 0.0,
    lid_force: float = 0.0,
    periodic_x: bool = True,
    box_height: float | None = None,
    cells_per_diameter: int = 4,
) -> SCRun:
    load = np.asarray(load, dtype=float)
    gradient = np.asarray(gradient, dtype=float)
    darcy = np.asarray(darcy, dtype=float)
    nt = load.size
    H = n * d
    lz = box_height if box_height is not None else 2.0 * H
    weight = (rho_s - rho_f) * g * np.pi * d**3 / 6.0

    def pid(ix, iy, k):
        return (ix * m + iy) * n + k

    pos = np.empty((m * m * n, 3))
    for ix in range(m):
        for iy in range(m):
            for k in range(n):
                pos[pid(ix, iy, k)] = ((ix + 0.5) * d, (iy + 0.5) * d, (k + 0.5) * d)

    counts, ci, cj, cpt, cf = [], [], [], [], []

    def add(i, j, force, point):
        ci.append(i)
        cj.append(j)
        cf.append(force)
        cpt.append(point)
    for t in range(nt):
        c0 = len(ci)
        if load[t] != 0.0:
            for ix in range(m):
                for iy in range(m):
                    x, y = (ix + 0.5) * d, (iy + 0.5) * d
                    for k in range(n - 1):
                        mag = load[t] * (n - k - 1) * weight + lid_force  # on the upper sphere, upward
                        lower, upper = pid(ix, iy, k), pid(ix, iy, k + 1)
                        if (ix + iy + k) % 2 == 0:   # both orderings of (i, j) occur
                            add(upper, lower, (0, 0, mag), (x, y, (k + 1) * d))
                        else:
                            add(lower, upper, (0, 0, -mag), (x, y, (k + 1) * d))
                    add(pid(ix, iy, 0), -1 - FACE_Z_MINUS, (0, 0, load[t] * n * weight + lid_force),
                        (x, y, 0.0))
                    if lid_force:
                        add(pid(ix, iy, n - 1), -1 - FACE_Z_PLUS, (0, 0, -lid_force), (x, y, n * d))
        if lateral_force:
            for ix in range(m):
                for iy in range(m):
                    for k in range(n):
                        y, z = (iy + 0.5) * d, (k + 0.5) * d
                        if ix + 1 < m or periodic_x:
                            # force on ix from its +x neighbour: pushed towards -x (compression)
                            add(pid(ix, iy, k), pid((ix + 1) % m, iy, k), (-lateral_force, 0, 0),
                                ((ix + 1) * d, y, z))
                        else:
                            add(pid(ix, iy, k), -1 - FACE_X_PLUS, (-lateral_force, 0, 0), (m * d, y, z))
                        if ix == 0 and not periodic_x:
                            add(pid(ix, iy, k), -1 - FACE_X_MINUS, (lateral_force, 0, 0), (0.0, y, z))
        counts.append(len(ci) - c0)

    dx = d / cells_per_diameter
    z_slice = (np.arange(int(round(lz / dx))) + 0.5) * dx
    pressure = gradient[:, None] * rho_f * g * (H - z_slice[None, :])
    inside = z_slice <= H
    q = np.where(inside[None, :], darcy[:, None], 3.0 * darcy[:, None] + 1e-3)

    time = np.linspace(0.0, 0.5 * (nt - 1), nt)
    npart = pos.shape[0]
    seepage = np.zeros((nt, npart, 3))
    seepage[:, :, 2] = gradient[:, None] * rho_f * g * d**3
    A = lambda units, long_name: {"units": units, "long_name": long_name}
    ds = xr.Dataset(
        {
            "position": (("time", "particle", "axis"), np.broadcast_to(pos, (nt, npart, 3)).copy(),
                         A("m", "particle centre position")),
            "velocity": (("time", "particle", "axis"), np.zeros((nt, npart, 3)),
                         A("m s-1", "particle velocity")),
            "angular_velocity": (("time", "particle", "axis"), np.zeros((nt, npart, 3)),
                                 A("rad s-1", "particle angular velocity")),
            "hydrodynamic_force": (("time", "particle", "axis"), seepage,
                                   A("N", "hydrodynamic force on the particle")),
            "radius": (("particle",), np.full(npart, d / 2), A("m", "particle radius")),
            "particle_density": (("particle",), np.full(npart, rho_s), A("kg m-3", "particle density")),
            "superficial_velocity": (("time", "z_slice"), q, A("m s-1", "superficial velocity")),
            "fluid_pressure": (("time", "z_slice"), pressure, A("Pa", "mean excess fluid pressure")),
            "mean_fluid_velocity": (("time", "z_slice", "axis"), np.zeros((nt, z_slice.size, 3)),
                                    A("m s-1", "mean fluid velocity")),
            "contact_count": (("time",), np.array(counts, dtype=np.int32),
                              {**A("1", "number of contacts"), "sample_dimension": "contact"}),
            "contact_i": (("contact",), np.array(ci, dtype=np.int32), A("1", "particle i of the contact")),
            "contact_j": (("contact",), np.array(cj, dtype=np.int32),
                          A("1", "particle j of the contact (negative: wall -1-face)")),
            "contact_point": (("contact", "axis"), np.array(cpt, dtype=float).reshape(-1, 3),
                              A("m", "contact point")),
            "contact_force": (("contact", "axis"), np.array(cf, dtype=float).reshape(-1, 3),
                              A("N", "contact force on i from j")),
        },
        coords={
            "time": ("time", time, A("s", "simulated time")),
            "particle": ("particle", np.arange(npart), A("1", "particle index")),
            "axis": ("axis", np.array(["x", "y", "z"]), {"long_name": "Cartesian axis"}),
            "z_slice": ("z_slice", z_slice, A("m", "height of the lattice slice centre")),
        },
        attrs={
            "box_lo": np.zeros(3),
            "box_hi": np.array([m * d, m * d, lz]),
            "periodic": np.array([int(periodic_x), 1, 0], dtype=np.int32),
            "gravity": np.array([0.0, 0.0, -g]),
            "fluid_density": rho_f,
            "fluid_viscosity": 1e-6,
            "numerics_json": f'{{"dx_m": {dx!r}}}',
        },
    )
    return SCRun(ds, m, n, d, weight, load, lateral_force, gradient, darcy)


@pytest.fixture
def sc_run_factory():
    return make_sc_run


@pytest.fixture
def write_run(tmp_path):
    """Write a synthetic run through the project's writer (so it carries real provenance)."""

    def _write(run: SCRun, name: str = "run.nc", config: dict | None = None):
        path = tmp_path / name
        write_netcdf_atomic(run.ds, path, config=config or {"scene": "synthetic-sc", "n": run.n})
        return path

    return _write
