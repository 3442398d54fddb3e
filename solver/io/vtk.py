"""ParaView-ready output: particles as a VTU point cloud, the fluid as VTU voxels, a ``.pvd`` time index.

The VTK files are written by meshio (the maintained mesh I/O library); this module only lays out the
arrays. Three kinds of file:

* **particles** (``write_particles``): one VTU point per sphere, each with a ``vertex`` cell so every
  ParaView filter sees it; point data ``radius`` [m], ``diameter`` [m], ``velocity`` [m s-1], ``id``
  and any extra per-particle arrays (``hydrodynamic_force`` [N], ``contact_force`` [N], ...).
  In ParaView: *Glyph* (type Sphere, *Scale Array* ``diameter``, scale factor 1: the glyph sphere has
  radius 0.5) draws the grains at their true size; or *Point Gaussian* with *Scale Array* ``radius``.
* **fluid** (``write_fluid``): one hexahedral VTU cell (a voxel of edge ``dx``) per lattice site, cell
  data ``pressure`` [Pa] (excess pressure, as in the run file), ``velocity`` [m s-1] and ``phi`` (solid
  fraction, MISSION eq. 12). Lattice site ``(i, j, k)`` is the cell centred at
  ``origin + (i + 1/2, j + 1/2, k + 1/2) dx`` (the LBM's cell-centred nodes), so ``origin`` is the
  lower corner of the fluid domain. *Cell Data to Point Data* gives smooth contours; *Threshold* on
  ``phi`` shows the solid.
* **time series** (``ParaViewSeries``): a ``.pvd`` collection per kind (``particles.pvd``,
  ``fluid.pvd``) listing each step's VTU with its simulated time; open the ``.pvd`` in ParaView and
  the time slider walks through the run. The ``.pvd`` is a ten-line XML index (written with
  xml.etree); the data files are meshio's. Why not meshio's XDMF ``TimeSeriesWriter``: it writes one
  mesh for all steps and only data per step, but particles move, so every step has new points.

Every file is written atomically (temporary file in the same folder, then ``os.replace``), and the
``.pvd`` is rewritten after each step, so a killed run leaves a valid series of the steps it finished.
A resumed run that writes a time already listed replaces that entry.

From a finished run file (docs/architecture.md "Run file") the particles of chosen output times, with
the contact force summed per particle from the contact list, are exported by::

    python -m solver.io.vtk results/runs/1p0/run.nc --out results/paraview/1p0 [--times 0.5 1.0]

(the run file stores the fluid only as horizontal-slice averages, so the 3D fluid field is written by
the run itself through ``ParaViewSeries.write(..., fluid=...)`` at its chosen times.)
"""

from __future__ import annotations

import argparse
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import meshio
import numpy as np

# VTK_HEXAHEDRON corner order: bottom face counter-clockwise, then the top face (VTK file formats)
_HEX_CORNERS = np.array(
    [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], dtype=np.int64
)


# -- checks ---------------------------------------------------------------------------------------------
def _finite(name: str, a: np.ndarray) -> np.ndarray:
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(
            f"{name} holds {bad} NaN/Inf value(s): refusing to write them to ParaView silently; "
            "check the run that produced them (a diverged step?)"
        )
    return a


def _per_particle(name: str, value, n: int) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype.kind not in "fiub":
        raise ValueError(f"{name} has dtype {a.dtype}; per-particle data must be numeric")
    if a.shape == (n,) or a.shape == (n, 3):
        return _finite(name, a.astype(np.float64) if a.dtype.kind == "f" else a)
    raise ValueError(
        f"{name} has shape {a.shape}; per-particle data must be ({n},) or ({n}, 3) for {n} particles"
    )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _publish(tmp: str, path: Path) -> None:
    """Move the finished temporary file into place with ordinary permissions (mkstemp makes it 0600)."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


def _write_atomic(path: Path, mesh: meshio.Mesh) -> Path:
    path = Path(path)
    if path.suffix != ".vtu":
        raise ValueError(f"path {str(path)!r} must end in .vtu (VTK XML unstructured grid)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        meshio.write(tmp, mesh, file_format="vtu", binary=True, compression="zlib")
        _publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


# -- particles ------------------------------------------------------------------------------------------
def write_particles(path, position, velocity, radius, **point_data) -> Path:
    """Write the spheres as a VTU point cloud (one ``vertex`` cell per particle).

    ``position (N, 3)`` [m], ``velocity (N, 3)`` [m s-1], ``radius (N,)`` [m]; every keyword is one more
    point-data array of shape ``(N,)`` or ``(N, 3)`` (e.g. ``hydrodynamic_force``, ``contact_force`` [N],
    ``angular_velocity`` [rad s-1]). Adds ``diameter`` and ``id`` (the particle index).
    """
    x = np.asarray(position, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"position has shape {x.shape}; it must be (N, 3) [m]")
    n = x.shape[0]
    _finite("position", x)
    r = _per_particle("radius", radius, n)
    if r.ndim != 1:
        raise ValueError(f"radius has shape {r.shape}; it must be ({n},) [m]")
    if np.any(r <= 0):
        raise ValueError(f"radius holds {int(np.count_nonzero(r <= 0))} value(s) <= 0; radii must be > 0 m")
    data = {
        "velocity": _per_particle("velocity", velocity, n),
        "radius": r,
        "diameter": 2.0 * r,
        "id": np.arange(n, dtype=np.int64),
    }
    for name, value in point_data.items():
        if name in data:
            raise ValueError(f"point_data name {name!r} is reserved ({sorted(data)} are always written)")
        data[name] = _per_particle(name, value, n)
    if data["velocity"].shape != (n, 3):
        raise ValueError(f"velocity has shape {data['velocity'].shape}; it must be ({n}, 3) [m s-1]")
    cells = [meshio.CellBlock("vertex", np.arange(n, dtype=np.int64)[:, None])]
    return _write_atomic(Path(path), meshio.Mesh(x, cells, point_data=data))


# -- fluid ----------------------------------------------------------------------------------------------
def voxel_mesh(origin, dx: float, shape: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Corner points ``((nx+1)(ny+1)(nz+1), 3)`` and hexahedra ``(nx ny nz, 8)`` of a uniform lattice.

    Cell ``c = (i ny + j) nz + k`` (C order, z fastest: the order of ``array.ravel()``) is the voxel
    ``[origin + (i, j, k) dx, origin + (i+1, j+1, k+1) dx]``.
    """
    nx, ny, nz = (int(s) for s in shape)
    o = np.asarray(origin, dtype=np.float64)
    gx, gy, gz = (o[a] + dx * np.arange(m + 1) for a, m in enumerate((nx, ny, nz)))
    points = np.stack(np.meshgrid(gx, gy, gz, indexing="ij"), axis=-1).reshape(-1, 3)
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    corners = ((i[:, None] + _HEX_CORNERS[:, 0]) * (ny + 1) + (j[:, None] + _HEX_CORNERS[:, 1])) * (nz + 1) \
        + (k[:, None] + _HEX_CORNERS[:, 2])
    return points, corners


def write_fluid(path, origin, dx: float, pressure, velocity, phi, **cell_data) -> Path:
    """Write the lattice as VTU voxels with cell data ``pressure``, ``velocity`` and ``phi``.

    ``origin (3,)`` [m]: lower corner of the fluid domain (site ``(0,0,0)`` is centred at
    ``origin + dx/2``); ``dx`` [m]; ``pressure (nx, ny, nz)`` [Pa] (excess pressure
    ``(rho - rho_0) c_s^2`` in physical units); ``velocity (3, nx, ny, nz)`` [m s-1] (the LBM layout of
    docs/architecture.md); ``phi (nx, ny, nz)`` solid fraction in [0, 1]. Keywords: more cell data of
    shape ``(nx, ny, nz)`` or ``(3, nx, ny, nz)`` (e.g. ``density``).
    """
    p = np.asarray(pressure, dtype=np.float64)
    if p.ndim != 3:
        raise ValueError(f"pressure has shape {p.shape}; it must be (nx, ny, nz) [Pa]")
    shape = p.shape
    if not float(dx) > 0.0:
        raise ValueError(f"dx = {dx} must be > 0 m (the lattice spacing)")
    o = np.asarray(origin, dtype=np.float64)
    if o.shape != (3,):
        raise ValueError(f"origin has shape {o.shape}; it must be (3,) [m], the domain's lower corner")

    def field(name, value):
        a = np.asarray(value, dtype=np.float64)
        if a.shape == shape:
            return _finite(name, a).ravel()
        if a.shape == (3, *shape):
            return _finite(name, a).reshape(3, -1).T.copy()
        raise ValueError(
            f"{name} has shape {a.shape}; it must be {shape} (scalar) or {(3, *shape)} (vector, the LBM "
            "layout (3, nx, ny, nz))"
        )

    u = field("velocity", velocity)
    if u.ndim != 2:
        raise ValueError(f"velocity must be a vector field of shape {(3, *shape)} [m s-1]")
    solid = field("phi", phi)
    if solid.ndim != 1:
        raise ValueError(f"phi must be a scalar field of shape {shape}")
    if solid.min() < -1e-6 or solid.max() > 1.0 + 1e-6:
        raise ValueError(f"phi spans [{solid.min():.4g}, {solid.max():.4g}]; a solid fraction lies in [0, 1]")
    data = {"pressure": field("pressure", p), "velocity": u, "phi": solid}
    for name, value in cell_data.items():
        if name in data:
            raise ValueError(f"cell_data name {name!r} is reserved (pressure, velocity, phi)")
        data[name] = field(name, value)
    points, hexes = voxel_mesh(o, float(dx), shape)
    mesh = meshio.Mesh(points, [meshio.CellBlock("hexahedron", hexes)],
                       cell_data={k: [v] for k, v in data.items()})
    return _write_atomic(Path(path), mesh)


# -- time series ----------------------------------------------------------------------------------------
def write_pvd(path, entries: Sequence[tuple[float, str]]) -> Path:
    """Write a ParaView collection: ``entries`` = ``(time_s, file relative to the .pvd)``, ascending time."""
    path = Path(path)
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, f in sorted(entries, key=lambda e: e[0]):
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0", file=str(f))
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "wb") as fh:
        ET.ElementTree(root).write(fh, encoding="utf-8", xml_declaration=True)
    _publish(tmp, path)
    return path


def read_pvd(path) -> list[tuple[float, str]]:
    """The ``(time_s, file)`` entries of a ``.pvd`` collection, files relative to the ``.pvd``."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


class ParaViewSeries:
    """A ParaView time series in ``directory``: ``particles.pvd`` + ``particles/``, ``fluid.pvd`` + ``fluid/``

    ``series.write(time_s, particles=dict(position=..., velocity=..., radius=..., contact_force=...),
    fluid=dict(origin=..., dx=..., pressure=..., velocity=..., phi=...))`` writes the VTU of each kind
    given (keyword arguments of :func:`write_particles` / :func:`write_fluid`) and rewrites its ``.pvd``.
    An existing series in ``directory`` is continued (a resumed run); a time already listed is replaced.
    """

    KINDS = ("particles", "fluid")

    def __init__(self, directory):
        self.directory = Path(directory)
        self.entries: dict[str, dict[float, str]] = {}
        for kind in self.KINDS:
            pvd = self.directory / f"{kind}.pvd"
            self.entries[kind] = dict(read_pvd(pvd)) if pvd.exists() else {}

    def write_state(self, time_s: float, coupled, particles, units, step: int | None = None) -> list[Path]:
        """Write the current state of a run (see :func:`state_snapshot`) at simulated ``time_s``."""
        parts, fluid = state_snapshot(coupled, particles, units)
        return self.write(time_s, particles=parts, fluid=fluid, step=step)

    def write(self, time_s: float, *, particles: Mapping | None = None, fluid: Mapping | None = None,
              step: int | None = None) -> list[Path]:
        t = float(time_s)
        if not np.isfinite(t):
            raise ValueError(f"time_s = {time_s} must be a finite simulated time [s]")
        if particles is None and fluid is None:
            raise ValueError("give particles=dict(...) and/or fluid=dict(...) to write")
        written = []
        for kind, data, writer in (("particles", particles, write_particles), ("fluid", fluid, write_fluid)):
            if data is None:
                continue
            entries = self.entries[kind]
            # one file per time; a replaced time keeps its file name
            name = entries.get(t) or f"{kind}/{kind}_{len(entries) if step is None else step:06d}.vtu"
            written.append(writer(self.directory / name, **data))
            entries[t] = name
            write_pvd(self.directory / f"{kind}.pvd", sorted(entries.items()))
        return written


# -- from a running simulation -------------------------------------------------------------------------
def state_snapshot(coupled, particles, units, origin=(0.0, 0.0, 0.0)) -> tuple[dict, dict | None]:
    """:func:`write_particles` and :func:`write_fluid` arguments of the current state of a run, in SI.

    ``coupled``: the ``solver.coupling.step.CoupledStep`` (or None for a DEM-only run), ``particles``:
    its DEM system, ``units``: the run's ``solver.units.Units``; ``origin``: the fluid domain's lower
    corner [m] (0 for scenes, whose domain starts at the origin). Fluid pressure is the excess pressure
    ``(rho - 1) c_s^2`` of the lattice in Pa, as in the run file.
    """
    c = particles.contacts()
    parts = {
        "position": particles.position,
        "velocity": particles.velocity,
        "radius": particles.radius,
        "angular_velocity": particles.angular_velocity,
        "contact_force": contact_force_sum(particles.n, c["i"], c["j"], c["force"]),
        "hydrodynamic_force": coupled.force if coupled is not None else np.zeros_like(particles.position),
    }
    if coupled is None:
        return parts, None
    rho, u = coupled.fluid.moments()
    fluid = {
        "origin": np.asarray(origin, dtype=np.float64),
        "dx": float(units.dx_m),
        "pressure": np.asarray(units.to_physical((rho.astype(np.float64) - 1.0) / 3.0, "pressure")),
        "velocity": np.asarray(units.to_physical(u.astype(np.float64), "velocity")),
        "phi": coupled.solid.dense_phi(),
    }
    return parts, fluid


# -- from a run file ------------------------------------------------------------------------------------
def contact_force_sum(n_particles: int, i, j, force) -> np.ndarray:
    """Total contact force on each particle [N] from a contact list (each contact once, force on i from j).

    Particle ``i`` gets ``+f``, particle ``j`` (if ``j >= 0``; ``j < 0`` is a wall) gets ``-f``
    (Newton's third law).
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    f = np.asarray(force, dtype=np.float64).reshape(-1, 3)
    total = np.zeros((n_particles, 3))
    np.add.at(total, i, f)
    other = j >= 0
    np.add.at(total, j[other], -f[other])
    return total


def particles_at(run, k: int) -> dict[str, np.ndarray]:
    """The :func:`write_particles` arguments of output ``k`` of a run dataset (architecture "Run file")."""
    missing = [v for v in ("position", "velocity", "radius", "contact_count", "contact_i", "contact_j",
                           "contact_force") if v not in run]
    if missing:
        raise ValueError(f"the run file lacks {missing}: not a run file of docs/architecture.md \"Run file\"")
    n = run.sizes["particle"]
    counts = np.asarray(run["contact_count"].values, dtype=np.int64)
    start = int(counts[:k].sum())
    sl = slice(start, start + int(counts[k]))
    out = {
        "position": run["position"].values[k],
        "velocity": run["velocity"].values[k],
        "radius": run["radius"].values,
        "contact_force": contact_force_sum(n, run["contact_i"].values[sl], run["contact_j"].values[sl],
                                           run["contact_force"].values[sl]),
    }
    for name in ("hydrodynamic_force", "angular_velocity"):
        if name in run:
            out[name] = run[name].values[k]
    if "particle_density" in run:
        out["particle_density"] = run["particle_density"].values
    return out


def export_run(run_path, out_dir, times: Sequence[float] | None = None) -> Path:
    """Particles of a run file at the output times nearest ``times`` (default: all) as a ParaView series."""
    import xarray as xr

    with xr.open_dataset(run_path, decode_times=False) as run:
        t = np.asarray(run["time"].values, dtype=float)
        if times is None:
            ks = range(t.size)
        else:
            spacing = float(np.min(np.diff(t))) if t.size > 1 else 0.0
            ks = []
            for want in times:
                k = int(np.argmin(np.abs(t - want)))
                if abs(t[k] - want) > 0.5 * spacing + 1e-9 * max(1.0, abs(want)):
                    raise ValueError(
                        f"--times {want} s is not on the record of {run_path} ([{t[0]:.4g}, {t[-1]:.4g}] s, "
                        f"output every {spacing:.4g} s); pick times inside it"
                    )
                ks.append(k)
        series = ParaViewSeries(out_dir)
        for k in ks:
            series.write(float(t[k]), particles=particles_at(run, k), step=k)
    return Path(out_dir) / "particles.pvd"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m solver.io.vtk",
        description="Export the particles of a run file as a ParaView time series (particles.pvd).")
    parser.add_argument("run", help="run netCDF (python -m solver run ... --out RUN.nc)")
    parser.add_argument("--out", required=True, help="folder for particles.pvd and particles/*.vtu")
    parser.add_argument("--times", type=float, nargs="+", help="simulated times [s] (default: every output)")
    args = parser.parse_args(argv)
    from solver.io.netcdf import require_netcdf
    from solver.io.outputs import output_problem

    if not Path(args.run).is_file():
        parser.error(f"run file {args.run!r} does not exist: run `python -m solver run` first")
    try:
        require_netcdf(args.run, "netCDF run file (python -m solver run writes one)")
    except ValueError as exc:
        parser.error(f"{args.run}: {exc}")
    if (problem := output_problem(args.out, folder=True)) is not None:
        parser.error(f"--out {problem}")
    try:
        pvd = export_run(args.run, args.out, args.times)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        parser.exit(2, f"error: {exc}\n")
    print(pvd)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
