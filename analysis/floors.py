"""The physics floors of the sand-boiling study (issue 6 item 5), evaluated on ``results/sweep.nc``.

At one output time (the plots' profile time):

* **below i_c** (``i <= 0.9 i_c``): the bed height changes by less than 0.5 %, and every layer's
  effective stress follows Terzaghi within 15 %: ``|sigma'_zz / sigma'_T - 1| <= 0.15`` with
  ``sigma'_T`` = ``terzaghi_stress_zz``, Terzaghi's principle ``sigma' = sigma_v - u`` applied to the
  actual specimen (the measured solid above and the measured excess pore pressure, layer means;
  :mod:`analysis.stress`). The ratio to the textbook line ``(i_c - i) gamma_w z`` (uniform porosity and
  gradient) is reported beside it; it is not the floor, because in a bed a few grains deep the loose
  surface zone carries little head loss and the pore pressure is not linear in depth;
* **above i_c** (``i >= 1.06 i_c``): the bed expands by at least 2 %, and the effective stress has
  collapsed toward zero: the bed-mean ``sigma'_zz`` is at most 15 % of its value without flow,
  ``sum_k sigma'_k <= 0.15 sum_k gamma' z_k`` (``gamma' = i_c gamma_w``; Terzaghi: zero above i_c).

In both regimes the bed must stand free of the DEM lid at that time (``lid_pressure`` = 0): a bed pressed
against the top of the column is confined, and its height and stresses then measure the lid, not the
seepage.

``i`` is the configured gradient across the bed, ``i_c`` the sweep's ``critical_gradient_theory``.

CLI: ``python -m analysis.floors results/sweep.nc [--time 0.2]`` (default: the sweep's profile time,
attribute ``profile_time_s``) prints one line per gradient and exits 1 when a floor is not met.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

BELOW_FRACTION = 0.9         # i <= 0.9 i_c
ABOVE_FRACTION = 1.06        # i >= 1.06 i_c
MAX_HEIGHT_CHANGE = 0.005    # below i_c: |H/H0 - 1| < 0.5 %
TERZAGHI_TOLERANCE = 0.15    # below i_c: each layer within 15 % of Terzaghi
MIN_EXPANSION = 0.02         # above i_c: H/H0 - 1 >= 2 %
MAX_RESIDUAL_STRESS = 0.15   # above i_c: bed-mean sigma' <= 15 % of gamma' z


@dataclass
class GradientFloor:
    gradient: float
    regime: str                     # "below", "above" or "transition" (no floor)
    height_change: float            # H(t)/H(0) - 1
    stress: np.ndarray              # sigma'_zz per layer [Pa]
    terzaghi: np.ndarray            # Terzaghi on the specimen per layer [Pa]
    line: np.ndarray                # max(0, (i_c - i) gamma_w z) per layer [Pa]
    at_rest: np.ndarray             # gamma' z per layer [Pa]
    lid_pressure: float = 0.0       # the DEM lid's push on the grains per area [Pa] (> 0: confined)
    failures: list[str] = field(default_factory=list)

    @property
    def ratio_terzaghi(self) -> np.ndarray:
        return self.stress / self.terzaghi

    @property
    def ratio_line(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.line > 0, self.stress / self.line, np.nan)

    @property
    def bed_ratio_line(self) -> float:
        """Bed-mean sigma' over Terzaghi's line, sum sigma'_k / sum (i_c - i) gamma_w z_k (NaN at or above
        i_c, where the line is zero): the line integrated over the bed, not a floor."""
        total = float(self.line.sum())
        return float(self.stress.sum() / total) if total > 0 else float("nan")

    @property
    def residual_stress(self) -> float:
        """Bed-mean sigma' over its value without flow, sum sigma'_k / sum gamma' z_k."""
        return float(self.stress.sum() / self.at_rest.sum())

    @property
    def ok(self) -> bool:
        return not self.failures


def default_time(sweep: xr.Dataset) -> float | None:
    """The sweep's profile time (attribute ``profile_time_s``, from ``analysis.profile_time_s``), or None
    (the last output) for a sweep collected without one."""
    t = sweep.attrs.get("profile_time_s")
    return None if t is None else float(t)


def time_index(time: np.ndarray, wanted: float | None) -> int:
    from analysis.plots import select_time

    return select_time(np.asarray(time, dtype=float), wanted)


def evaluate(sweep: xr.Dataset, time: float | None = None) -> list[GradientFloor]:
    """One :class:`GradientFloor` per gradient of the sweep, at ``time`` (default: the last output)."""
    k = time_index(sweep["time"].values, time)
    i_c = float(sweep.attrs["critical_gradient_theory"])
    gamma_w = float(sweep.attrs["fluid_density"]) * float(sweep.attrs["gravity"])
    depth = np.asarray(sweep["layer_depth"].values, dtype=float)
    rows = []
    lid = (np.asarray(sweep["lid_pressure"].values, dtype=float) if "lid_pressure" in sweep.variables
           else np.zeros(sweep["bed_height"].shape))
    for n, g in enumerate(np.asarray(sweep["gradient"].values, dtype=float)):
        H = np.asarray(sweep["bed_height"].values[n], dtype=float)
        row = GradientFloor(
            gradient=float(g),
            regime="below" if g <= BELOW_FRACTION * i_c else "above" if g >= ABOVE_FRACTION * i_c
            else "transition",
            height_change=float(H[k] / H[0] - 1.0),
            stress=np.asarray(sweep["effective_stress_zz"].values[n, :, k], dtype=float),
            terzaghi=np.asarray(sweep["terzaghi_stress_zz"].values[n, :, k], dtype=float),
            line=np.maximum(0.0, (i_c - g) * gamma_w * depth),
            at_rest=i_c * gamma_w * depth,
            lid_pressure=float(lid[n, k]),
        )
        if row.regime != "transition" and row.lid_pressure > 0.0:
            row.failures.append(f"grains press on the DEM lid (lid pressure {row.lid_pressure:.3g} Pa): the "
                                "bed is confined; evaluate an earlier --time or raise "
                                "column.headroom_diameters")
        if row.regime == "below":
            if not abs(row.height_change) < MAX_HEIGHT_CHANGE:
                row.failures.append(f"bed height changed by {100 * row.height_change:.3f} % (floor: < 0.5 %)")
            for m, ratio in enumerate(row.ratio_terzaghi):
                if not abs(ratio - 1.0) <= TERZAGHI_TOLERANCE:
                    row.failures.append(f"layer {m + 1}: sigma'/Terzaghi = {ratio:.3f} (floor: 1 +- 0.15)")
        elif row.regime == "above":
            if not row.height_change >= MIN_EXPANSION:
                row.failures.append(f"bed expanded by {100 * row.height_change:.3f} % (floor: >= 2 %)")
            if not row.residual_stress <= MAX_RESIDUAL_STRESS:
                row.failures.append(f"bed-mean sigma' is {100 * row.residual_stress:.1f} % of its value "
                                    "without flow (floor: <= 15 %)")
        rows.append(row)
    return rows


def _num(x: float) -> str:
    """Three decimals, or "-" where the ratio is undefined (Terzaghi's line is zero at and above i_c)."""
    return f"{x:.3f}" if np.isfinite(x) else "-"


def summary_lines(rows: list[GradientFloor], i_c: float) -> list[str]:
    out = []
    for r in rows:
        head = f"i = {r.gradient:.4g} ({r.gradient / i_c:.3f} i_c, {r.regime}): H/H0 - 1 = " \
               f"{100 * r.height_change:+.3f} %"
        if r.regime == "above":
            head += f", bed-mean sigma'/(gamma' z) = {r.residual_stress:.3f}"
        out.append(head)
        if r.regime == "above":  # Terzaghi: zero; the stress against its value without flow
            out.append("    sigma'/(gamma' z) per layer 1..n: "
                       + " ".join(f"{x:.3f}" for x in r.stress / r.at_rest)
                       + "; sigma' [Pa]: " + " ".join(f"{x:.1f}" for x in r.stress))
        else:
            out.append("    sigma'/Terzaghi(specimen) per layer 1..n: "
                       + " ".join(f"{x:.3f}" for x in r.ratio_terzaghi)
                       + "; sigma'/(i_c - i) gamma_w z: " + " ".join(_num(x) for x in r.ratio_line)
                       + f" (bed mean {_num(r.bed_ratio_line)})")
        out.append("    " + ("floor met" if r.ok else "FLOOR NOT MET: " + "; ".join(r.failures))
                   if r.regime != "transition" else "    (between 0.9 i_c and 1.06 i_c: no floor)")
    return out


SWEEP_VARIABLES = ("effective_stress_zz", "layer_depth", "bed_height")


def load_sweep(parser: argparse.ArgumentParser, path, attrs=()) -> xr.Dataset:
    """The sweep file at ``path``, loaded; a missing file, one that is not netCDF or one that lacks the
    sweep's variables (or ``attrs``) is a usage error of ``parser`` (exit 2) naming the file and the fix."""
    path = Path(path)
    if not path.is_file():
        parser.error(f"sweep file {str(path)!r} does not exist: run the sweep first (snakemake -j2) or "
                     "pass the path of a results/sweep.nc")
    from solver.io.netcdf import require_netcdf

    try:
        require_netcdf(path, "netCDF file")
    except ValueError as exc:
        parser.error(f"sweep file {str(path)!r}: {exc}: pass the sweep.nc that analysis.collect writes")
    try:
        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as ds:
            ds = ds.load()
    except (OSError, ValueError) as exc:
        parser.error(f"sweep file {str(path)!r} cannot be read as netCDF ({exc}); rerun the collect rule")
    missing = [v for v in SWEEP_VARIABLES if v not in ds] + [a for a in attrs if a not in ds.attrs]
    if missing:
        parser.error(f"sweep file {str(path)!r} lacks {missing}: it is not a sweep file of analysis.collect")
    return ds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.floors", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", help="results/sweep.nc from analysis.collect")
    parser.add_argument("--time", type=float, default=None,
                        help="output time [s] (default: the sweep's profile_time_s, else the last output)")
    args = parser.parse_args(argv)
    ds = load_sweep(parser, args.sweep, attrs=("critical_gradient_theory",))
    try:
        rows = evaluate(ds, default_time(ds) if args.time is None else args.time)
    except ValueError as exc:  # a --time off the record: the message names the record and the fix
        parser.error(str(exc))
    print("\n".join(summary_lines(rows, float(ds.attrs["critical_gradient_theory"]))))
    failed = [r for r in rows if not r.ok]
    print("all floors met" if not failed else f"{len(failed)} gradient(s) miss a floor", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
