"""Atomic, CF-style netCDF writing with provenance.

Every dataset the project writes goes through :func:`write_netcdf_atomic`: it stamps the resolved
configuration, its hash and the code version into the global attributes, checks that every data
variable carries ``units`` and ``long_name`` (CF conventions) and holds no NaN/Inf, writes to a
temporary file in the destination folder and moves it into place with ``os.replace`` — so a killed
run never leaves a half-written file under the final name.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from solver.io.provenance import code_version

CONVENTIONS = "CF-1.10"


NETCDF_MAGIC = (b"\x89HDF", b"CDF\x01", b"CDF\x02", b"CDF\x05")  # netCDF-4 (HDF5), classic, 64-bit, CDF-5


def require_netcdf(path: str | os.PathLike, what: str = "netCDF file") -> None:
    """Raise ValueError saying what the file seems to be if ``path`` does not start as a netCDF file does
    (xarray's own message for, say, a YAML file lists its installed IO backends); callers name the file."""
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head not in NETCDF_MAGIC:
        text = head.isascii() and head.strip() != b""
        hint = "; it reads as text (a YAML scene or config?)" if text else ""
        raise ValueError(f"not a {what}{hint}")


def config_hash(config: dict[str, Any] | None) -> str:
    """SHA-256 of the canonical JSON form of a resolved configuration."""
    if config is None:
        return ""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def stamp_provenance(ds: xr.Dataset, config: dict[str, Any] | None = None) -> xr.Dataset:
    """Return ``ds`` with CF and provenance global attributes added."""
    ds = ds.copy()
    ds.attrs.setdefault("Conventions", CONVENTIONS)
    ds.attrs["code_version"] = code_version()
    ds.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    if config is not None:
        ds.attrs["config_json"] = json.dumps(config, sort_keys=True, default=str)
        ds.attrs["config_sha256"] = config_hash(config)
    return ds


def check_cf(ds: xr.Dataset, allow_nan: tuple[str, ...] = ()) -> None:
    """Refuse a dataset whose variables lack ``units``/``long_name`` or hold NaN/Inf."""
    problems = []
    for name, var in {**ds.data_vars, **ds.coords}.items():
        if "long_name" not in var.attrs:
            problems.append(f"variable {name!r} has no long_name")
        if "units" not in var.attrs and var.dtype.kind in "fiu":
            problems.append(f"variable {name!r} has no units")
        if var.dtype.kind == "f" and name not in allow_nan and not np.all(np.isfinite(var.values)):
            problems.append(f"variable {name!r} holds NaN or Inf")
    if problems:
        raise ValueError("refusing to write netCDF: " + "; ".join(problems))


def write_netcdf_atomic(
    ds: xr.Dataset,
    path: str | os.PathLike,
    *,
    config: dict[str, Any] | None = None,
    allow_nan: tuple[str, ...] = (),
) -> Path:
    """Write ``ds`` to ``path`` atomically (temp file in the same folder, then ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = stamp_provenance(ds, config)
    check_cf(ds, allow_nan=allow_nan)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="netcdf4")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are for collaborators too
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
