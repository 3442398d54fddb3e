"""The ramp run's stress path: one bed under a slowly rising hydraulic gradient.

MISSION.md leaves open which mechanism turns a static, contact-supported pile into boiling; the sweep
answers "what state at each gradient", the ramp "how the bed gets there". The ramp run (``ramp:`` in the
sweep config; :func:`solver.sweep.ramp_scene`) raises the head at the bottom face linearly, so that the
imposed gradient across the bed goes from ``gradient_from`` to ``gradient_to`` over ``ramp_s``. Its
stress file (:mod:`analysis.stress`, the same analysis as every sweep run) becomes ``ramp.nc``:

* ``imposed_gradient(time)`` -- the ramp's schedule ``i(t)`` (the head difference over the initial bed
  height, as for the sweep's runs);
* ``normalised_stress(layer, time)`` = ``sigma'_zz / (gamma' z)`` with ``gamma' = i_c gamma_w``, as the
  sweep's ``stress_vs_gradient.png``: Terzaghi's line for a uniform bed is ``1 - i / i_c``;
* ``bed_mean_stress(time)`` = ``sum_k sigma'_k / sum_k gamma' z_k`` (the sweep floor's residual stress);
* ``bed_expansion(time)`` = ``H(t) / H(0) - 1``;
* the measured gradient, Darcy velocity and lid pressure of the stress file.

**Onsets** (attributes, imposed gradient at the first output where it holds): ``onset_gradient_stress``
when the bed-mean stress first falls to ``RESIDUAL`` = 0.15 (the sweep's floor for "collapsed",
:mod:`analysis.floors`), ``onset_gradient_expansion`` when the bed first expands by ``EXPANSION`` =
0.5 % (the sweep's floor for "unchanged"). Both are compared with ``critical_gradient_theory``
``(Gs - 1)(1 - n0)``. An onset the ramp does not reach is stated in ``onset_note`` (no NaN is written).

A ramp is quasi-static when the bed's response time (the pore-pressure diffusion and the grains'
relaxation, ~0.05 s at the default sweep's scaled viscosity) is short against the time the ramp takes
to change ``i`` by the accuracy wanted; the figure overlays the sweep's constant-gradient runs at the
profile time, so a lag shows as a horizontal offset between the curve and the points.

CLI: ``python -m analysis.ramp STRESS.nc --ramp RAMP.yaml [--sweep SWEEP.nc] --out RAMP.nc
--plot stress_path.png --report ramp.md``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from analysis.collect import terzaghi_critical_gradient
from analysis.floors import MAX_HEIGHT_CHANGE, MAX_RESIDUAL_STRESS

RESIDUAL = MAX_RESIDUAL_STRESS  # bed-mean sigma' / (gamma' z) at which the bed counts as collapsed
EXPANSION = MAX_HEIGHT_CHANGE   # bed expansion at which the bed counts as lifted


def critical_gradient(stress: xr.Dataset) -> tuple[float, float]:
    """(i_c = (Gs - 1)(1 - n0), n0) from a stress file (its first output's porosity)."""
    n0 = float(stress["porosity"].values[0])
    rho_s, rho_f = float(stress.attrs["particle_density"]), float(stress.attrs["fluid_density"])
    return terzaghi_critical_gradient(rho_s, rho_f, n0), n0


def _first(mask: np.ndarray) -> int | None:
    hits = np.nonzero(mask)[0]
    return int(hits[0]) if hits.size else None


def ramp_dataset(stress: xr.Dataset, ramp) -> xr.Dataset:
    """``ramp.nc`` from the ramp run's stress dataset and its ramp config (:class:`solver.sweep.Ramp`)."""
    time = np.asarray(stress["time"].values, dtype=float)
    if time.size < 2:
        raise ValueError(f"the ramp's stress file has {time.size} output(s); a stress path needs at least 2")
    i_imp = np.asarray(ramp.gradient_at(time), dtype=float)
    i_c, n0 = critical_gradient(stress)
    gamma_w = float(stress.attrs["fluid_density"]) * float(stress.attrs["gravity"])
    depth = np.asarray(stress["layer_depth"].values, dtype=float)
    sigma = np.asarray(stress["effective_stress_zz"].values, dtype=float)  # (layer, time)
    unit = i_c * gamma_w * depth  # gamma' z per layer
    normalised = sigma / unit[:, None]
    bed_mean = sigma.sum(axis=0) / unit.sum()
    height = np.asarray(stress["bed_height"].values, dtype=float)
    expansion = height / height[0] - 1.0

    def var(dims, data, units, long_name):
        attrs = {"units": units, "long_name": long_name}
        return xr.Variable(dims, np.asarray(data, dtype=float) + 0.0, attrs)

    ds = xr.Dataset(
        {
            "imposed_gradient": var(("time",), i_imp, "1", "imposed hydraulic gradient across the bed (the "
                                    "ramp's head difference over the initial bed height)"),
            "measured_gradient": var(("time",), stress["measured_gradient"].values, "1",
                                     "hydraulic gradient across the bed from excess pressure at its bottom "
                                     "and surface"),
            "effective_stress_zz": var(("layer", "time"), sigma, "Pa",
                                       "vertical effective stress (Love-Weber sigma_zz with a slab weight)"),
            "terzaghi_stress_zz": var(("layer", "time"), stress["terzaghi_stress_zz"].values, "Pa",
                                      "Terzaghi effective stress of the actual specimen (buoyant weight of "
                                      "solid above minus excess pore pressure), layer mean"),
            "normalised_stress": var(("layer", "time"), normalised, "1",
                                     "sigma'_zz / (gamma' z), gamma' = i_c gamma_w (Terzaghi, uniform bed: "
                                     "1 - i / i_c)"),
            "bed_mean_stress": var(("time",), bed_mean, "1",
                                   "bed-mean normalised effective stress sum_k sigma'_k / sum_k gamma' z_k"),
            "layer_depth": var(("layer",), depth, "m",
                               "depth of the layer centre below the initial bed surface"),
            "layer_particle_count": xr.Variable(("layer",), np.asarray(stress["layer_particle_count"].values),
                                                {"units": "1", "long_name": "number of particles assigned "
                                                 "to the layer at the first time"}),
            "bed_height": var(("time",), height, "m", "bed height (surface minus bottom)"),
            "bed_expansion": var(("time",), expansion, "1", "bed expansion H(t) / H(0) - 1"),
            "darcy_velocity": var(("time",), stress["darcy_velocity"].values, "m s-1",
                                  "superficial (Darcy) velocity averaged over the slices inside the bed"),
            "lid_pressure": var(("time",), stress["lid_pressure"].values, "Pa",
                                "downward force of the DEM lid on the grains per cross-section area"),
            **{name: var(("layer", "time"), stress[name].values, stress[name].attrs["units"],
                         stress[name].attrs["long_name"])
               for name in ("coordination_number", "sliding_fraction") if name in stress.variables},
        },
        coords={
            "layer": ("layer", np.asarray(stress["layer"].values),
                      {"units": "1", "long_name": "layer number (1 = top)"}),
            "time": ("time", time, {"units": "s", "long_name": "simulated time"}),
        },
    )
    attrs = {
        "title": "stress path of the ramp run: one bed under a linearly rising hydraulic gradient",
        "critical_gradient_theory": i_c,
        "critical_gradient_definition": ("(Gs - 1)(1 - porosity_initial), "
                                         "Gs = particle_density / fluid_density"),
        "porosity_initial": n0,
        "ramp_gradient_from": float(ramp.gradient_from),
        "ramp_gradient_to": float(ramp.gradient_to),
        "ramp_start_s": float(ramp.start_s),
        "ramp_duration_s": float(ramp.ramp_s),
        "ramp_hold_s": float(ramp.hold_s),
        "ramp_rate_per_s": float((ramp.gradient_to - ramp.gradient_from) / ramp.ramp_s),
        "onset_residual_stress": RESIDUAL,
        "onset_expansion": EXPANSION,
    }
    for key in ("particle_density", "fluid_density", "fluid_viscosity", "gravity", "run_config_sha256",
                "run_code_version", "run_warnings"):
        if key in stress.attrs:
            attrs[key] = stress.attrs[key]
    notes = []
    for name, mask, what in (
        ("stress", bed_mean <= RESIDUAL, f"bed-mean sigma'/(gamma' z) <= {RESIDUAL}"),
        ("expansion", expansion >= EXPANSION, f"bed expansion >= {100 * EXPANSION:g} %"),
    ):
        k = _first(mask)
        if k is None:
            notes.append(f"{what}: not reached by the end of the run (i = {i_imp[-1]:.4g})")
            continue
        attrs[f"onset_gradient_{name}"] = float(i_imp[k])
        attrs[f"onset_time_{name}_s"] = float(time[k])
        attrs[f"onset_measured_gradient_{name}"] = float(ds["measured_gradient"].values[k])
        notes.append(f"{what}: first at t = {time[k]:.4g} s, imposed i = {i_imp[k]:.4g} "
                     f"({i_imp[k] / i_c:.3f} i_c), measured i = {ds['measured_gradient'].values[k]:.4g}")
    lid = _first(ds["lid_pressure"].values > 0.0)
    notes.append("grains press on the lid: never" if lid is None else
                 f"grains press on the lid from t = {time[lid]:.4g} s (imposed i = {i_imp[lid]:.4g}); "
                 "the bed height no longer measures expansion from there")
    attrs["onset_note"] = "; ".join(notes)
    ds.attrs.update(attrs)
    return ds


def sweep_points(sweep: xr.Dataset) -> dict[str, np.ndarray]:
    """The sweep's constant-gradient runs at its profile time, normalised as the ramp."""
    from analysis.floors import default_time, time_index

    t = np.asarray(sweep["time"].values, dtype=float)
    k = time_index(t, default_time(sweep))
    i_c = float(sweep.attrs["critical_gradient_theory"])
    gamma_w = float(sweep.attrs["fluid_density"]) * float(sweep.attrs["gravity"])
    unit = i_c * gamma_w * np.asarray(sweep["layer_depth"].values, dtype=float)
    sigma = np.asarray(sweep["effective_stress_zz"].values, dtype=float)[:, :, k]  # (gradient, layer)
    height = np.asarray(sweep["bed_height"].values, dtype=float)
    return {
        "time": np.array(t[k]),
        "gradient": np.asarray(sweep["gradient"].values, dtype=float),
        "normalised_stress": sigma / unit[None, :],
        "measured_gradient": np.asarray(sweep["measured_gradient"].values, dtype=float)[:, k],
        "bed_expansion": height[:, k] / height[:, 0] - 1.0,
    }


def plot(ds: xr.Dataset, path: str | os.PathLike, sweep: xr.Dataset | None = None) -> Path:
    """``stress_path.png``: normalised layer stress, measured gradient and bed expansion against the
    imposed gradient, with Terzaghi's line and (if given) the sweep's runs at its profile time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.plots import _save

    i = ds["imposed_gradient"].values
    i_c = float(ds.attrs["critical_gradient_theory"])
    layers = ds["layer"].values
    depth = ds["layer_depth"].values
    pts = sweep_points(sweep) if sweep is not None else None
    lcmap = plt.get_cmap("viridis")
    network = "coordination_number" in ds
    fig, axes = plt.subplots(2, 2, figsize=(12, 9)) if network else plt.subplots(1, 3, figsize=(15, 4.8))
    a1, a2, a3, a4 = (*axes.ravel(),) if network else (*axes, None)
    for m, layer in enumerate(layers):
        c = lcmap(m / max(1, layers.size - 1))
        a1.plot(i, ds["normalised_stress"].values[m], color=c, lw=1.5,
                label=f"layer {int(layer)} (z = {100 * depth[m]:.2g} cm)")
        if pts is not None:
            a1.plot(pts["gradient"], pts["normalised_stress"][:, m], "o", color=c, ms=5, mec="k", mew=0.5)
    a1.plot(i, ds["bed_mean_stress"].values, color="C3", lw=2.2, label="bed mean")
    il = np.linspace(min(0.0, i.min()), max(i.max(), i_c), 100)
    a1.plot(il, np.maximum(0.0, 1.0 - il / i_c), "k--", lw=1.2, label=r"Terzaghi $1 - i/i_c$")
    a1.axhline(RESIDUAL, color="0.5", lw=0.8, ls=":")
    a1.set_ylabel(r"$\sigma'_{zz} / (\gamma' z)$ [-]")
    a1.set_title(r"Layer effective stress ($\gamma' = i_c \gamma_w$)")
    if pts is not None:
        a1.plot([], [], "o", color="0.6", mec="k", mew=0.5, ms=5,
                label=f"sweep, constant i, t = {float(pts['time']):.3g} s")
    a1.legend(fontsize=7, loc="lower left")

    a2.plot(i, ds["measured_gradient"].values, color="C0", lw=1.8, label="ramp")
    if pts is not None:
        a2.plot(pts["gradient"], pts["measured_gradient"], "o", color="C0", mec="k", mew=0.5, ms=5,
                label="sweep, constant i")
    a2.plot(il, il, color="0.5", lw=0.8, ls="--", label="measured = imposed")
    a2.axhline(i_c, color="k", lw=0.8, ls=":")
    a2.set_ylabel("measured gradient across the bed [-]")
    a2.set_title("The bed holds at most its buoyant weight")
    a2.legend(fontsize=7, loc="upper left")

    lid = ds["lid_pressure"].values > 0.0
    if a4 is not None:
        for m, layer in enumerate(layers):
            c = lcmap(m / max(1, layers.size - 1))
            a4.plot(i, ds["coordination_number"].values[m], color=c, lw=1.5, label=f"layer {int(layer)}")
        a4.set_ylabel("grain-grain contacts per grain [-]")
        a4.set_title("Contact network")
        if "sliding_fraction" in ds:
            b4 = a4.twinx()
            ends = ds["coordination_number"].values * ds["layer_particle_count"].values[:, None]
            bed = (ds["sliding_fraction"].values * ends).sum(axis=0) / np.maximum(ends.sum(axis=0), 1e-300)
            b4.plot(i, 100 * bed, color="C3", lw=2.0, ls="--", label="sliding contacts (bed), right axis")
            b4.set_ylabel(r"contacts at the Coulomb limit $|F_t| = \mu F_n$ [%]", color="C3")
            b4.set_ylim(0, 100)
            b4.legend(fontsize=7, loc="upper right")
        a4.legend(fontsize=7, loc="lower left")
    a3.plot(i, 100 * ds["bed_expansion"].values, color="C3", lw=1.8, label="ramp")
    if lid.any():
        a3.plot(i[lid], 100 * ds["bed_expansion"].values[lid], "v", color="k", ms=5,
                label="grains press on the lid")
    if pts is not None:
        a3.plot(pts["gradient"], 100 * pts["bed_expansion"], "o", color="C3", mec="k", mew=0.5, ms=5,
                label="sweep, constant i")
    a3.axhline(100 * EXPANSION, color="0.5", lw=0.8, ls=":")
    a3.set_ylabel(r"bed expansion $H/H_0 - 1$ [%]")
    a3.set_title("Bed expansion")
    a3.legend(fontsize=7, loc="upper left")
    for ax in (a1, a2, a3, a4):
        if ax is None:
            continue
        ax.axvline(i_c, color="k", lw=1.0, ls=":")
        ax.text(i_c, 0.97, r" $i_c$", transform=ax.get_xaxis_transform(), ha="left", va="top")
        ax.set_xlabel("imposed hydraulic gradient i [-]")
    rate = float(ds.attrs["ramp_rate_per_s"])
    fig.suptitle(f"Stress path under a rising gradient (ramp di/dt = {rate:.3g} per s, i_c = {i_c:.3f})")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return _save(fig, Path(path))


def report(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """``ramp.md``: the onsets against i_c and the stress path at a few gradients."""
    from analysis.plots import _atomic

    i_c = float(ds.attrs["critical_gradient_theory"])
    lines = [
        "# The ramp run: stress path under a rising gradient",
        "",
        f"Imposed gradient from {ds.attrs['ramp_gradient_from']:g} to {ds.attrs['ramp_gradient_to']:g} over "
        f"{ds.attrs['ramp_duration_s']:g} s (di/dt = {ds.attrs['ramp_rate_per_s']:.3g} per s), starting at "
        f"t = {ds.attrs['ramp_start_s']:g} s. i_c = (Gs - 1)(1 - n0) = {i_c:.4f} (n0 = "
        f"{ds.attrs['porosity_initial']:.4f}).",
        "",
        "## Onsets",
        "",
    ]
    lines += [f"- {note}" for note in str(ds.attrs["onset_note"]).split("; ")]
    lines += ["", "## Stress path", "",
              "| t [s] | imposed i | i / i_c | measured i | bed mean sigma'/(gamma' z) | Terzaghi 1 - i/i_c "
              "| layers 1 ... n | expansion [%] |",
              "|---|---|---|---|---|---|---|---|"]
    i = ds["imposed_gradient"].values
    for target in np.linspace(i.min(), i.max(), 11):
        k = int(np.argmin(np.abs(i - target)))
        layers = ", ".join(f"{v:.2f}" for v in ds["normalised_stress"].values[:, k])
        lines.append(f"| {ds.time.values[k]:.3f} | {i[k]:.3f} | {i[k] / i_c:.3f} | "
                     f"{ds['measured_gradient'].values[k]:.3f} | {ds['bed_mean_stress'].values[k]:.3f} | "
                     f"{max(0.0, 1.0 - i[k] / i_c):.3f} | {layers} | "
                     f"{100 * ds['bed_expansion'].values[k]:.2f} |")
    text = "\n".join(lines) + "\n"
    return _atomic(Path(path), lambda tmp: Path(tmp).write_text(text))


def main(argv: list[str] | None = None) -> int:
    import yaml

    from solver.config import ConfigError, validate
    from solver.io.netcdf import write_netcdf_atomic
    from solver.sweep import Ramp

    ap = argparse.ArgumentParser(prog="python -m analysis.ramp", description=__doc__.split("\n")[0])
    ap.add_argument("stress", help="the ramp run's stress file (analysis.stress)")
    ap.add_argument("--ramp", required=True, help="resolved ramp YAML (written by the Snakefile)")
    ap.add_argument("--sweep", help="sweep.nc: overlay its constant-gradient runs")
    ap.add_argument("--out", required=True, help="ramp.nc to write")
    ap.add_argument("--plot", help="stress_path.png to write")
    ap.add_argument("--report", help="ramp.md to write")
    args = ap.parse_args(argv)
    from solver.io.outputs import output_problem

    for flag, path, example in (("--out", args.out, "ramp.nc"), ("--plot", args.plot, "stress_path.png"),
                                ("--report", args.report, "ramp.md")):
        if path is not None and (problem := output_problem(path, example=example)) is not None:
            ap.error(f"{flag} {problem}")
    try:
        data = yaml.safe_load(Path(args.ramp).read_text())
        ramp = validate(Ramp, (data or {}).get("ramp"), source=f"{args.ramp}: ramp.")
        with xr.open_dataset(args.stress) as st:
            ds = ramp_dataset(st.load(), ramp)
        sweep = xr.open_dataset(args.sweep).load() if args.sweep else None
    except ConfigError as exc:
        print(f"error: analysis.ramp: invalid ramp config:\n{exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: analysis.ramp: cannot read the inputs ({type(exc).__name__}: {exc}); run the ramp "
              "rules first (snakemake -j2)", file=sys.stderr)
        return 2
    write_netcdf_atomic(ds, args.out, config={"analysis": "ramp", "ramp": ramp.model_dump(mode="json"),
                                              "stress_file": Path(args.stress).name})
    if args.plot:
        plot(ds, args.plot, sweep)
    if args.report:
        report(ds, args.report)
    print(ds.attrs["onset_note"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
