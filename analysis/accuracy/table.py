"""The accuracy table: records of every run <-> results/accuracy.nc (CF attributes, one ``point`` dim)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from solver.io.netcdf import write_netcdf_atomic

__all__ = ["from_dataset", "load_table", "to_dataset", "write_table"]

_NUMERIC = {
    "error": ("1", "relative error against the case's reference (stability_lbm: kinetic energy ratio "
                   "E_end / E_0; stability_dem: max |E - E0| / KE0; pressure_channel: Darcy velocity against "
                   "drho -> 0; coupled_substeps: max |z - z_ref| / d)"),
    "wall_s": ("s", "wall time of the solver steps (after the first, JIT warm-up step)"),
    "cell_updates": ("1", "lattice cell updates (DEM cases: particle updates)"),
}


def to_dataset(records: list[dict]) -> xr.Dataset:
    n = len(records)
    data = {}
    for key, (units, long) in _NUMERIC.items():
        data[key] = ("point", np.array([float(r[key]) for r in records]), {"units": units, "long_name": long})
    data["unstable"] = ("point", np.array([int(bool(r.get("unstable", False))) for r in records], np.int8),
                        {"units": "1", "long_name": "1 where the run blew up or grew (stability cases)"})
    data["case"] = ("point", np.array([r["case"] for r in records], dtype=object),
                    {"long_name": "validation case"})
    settings = [json.dumps(r["settings"], sort_keys=True) for r in records]
    data["settings_json"] = ("point", np.array(settings, dtype=object),
                             {"long_name": "numerical settings of the run (JSON)"})
    extra = [{k: v for k, v in r.items() if k not in (*_NUMERIC, "unstable", "case", "settings")}
             for r in records]
    extra = [json.dumps(e, sort_keys=True, default=float) for e in extra]
    data["result_json"] = ("point", np.array(extra, dtype=object),
                           {"long_name": "further measured quantities (JSON)"})
    ds = xr.Dataset(data, coords={"point": ("point", np.arange(n), {"units": "1", "long_name": "run index"})})
    ds.attrs["title"] = "speed against accuracy: validation cases over numerical settings (issue 7)"
    return ds


def from_dataset(ds: xr.Dataset) -> list[dict]:
    out = []
    for i in range(ds.sizes["point"]):
        r = {"case": str(ds["case"].values[i]), "settings": json.loads(str(ds["settings_json"].values[i]))}
        for key in _NUMERIC:
            r[key] = float(ds[key].values[i])
        r["unstable"] = bool(ds["unstable"].values[i])
        r.update(json.loads(str(ds["result_json"].values[i])))
        out.append(r)
    return out


def write_table(records: list[dict], path, config: dict | None = None) -> None:
    write_netcdf_atomic(to_dataset(records), path, config=config)


def load_table(table) -> list[dict]:
    """Records from a path (.nc or .json), an xarray Dataset, or a list of records."""
    if isinstance(table, xr.Dataset):
        return from_dataset(table)
    if isinstance(table, (str, Path)):
        p = Path(table)
        if p.suffix == ".json":  # a list of records, or the solver's table with its planner points
            data = json.loads(p.read_text())
            return data["planner_points"] if isinstance(data, dict) else data
        from solver.io.netcdf import require_netcdf

        try:
            require_netcdf(p, "netCDF accuracy table (analysis.accuracy collect writes one) nor a .json")
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None
        with xr.open_dataset(p) as ds:
            return from_dataset(ds.load())
    return list(table)
