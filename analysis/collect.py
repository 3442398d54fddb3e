"""Collect the per-gradient stress files into one sweep dataset, ``results/sweep.nc``.

Dims ``gradient`` (the configured hydraulic gradient across the bed, ascending), ``layer`` (1 = top),
``time``. Variables ``effective_stress_zz(gradient, layer, time)`` [Pa], ``layer_depth(layer)`` [m],
``bed_height``, ``measured_gradient``, ``darcy_velocity``, ``porosity``, ``lid_pressure`` (the DEM lid's
push on the grains: > 0 once the bed has reached the top of the column), ``bed_dispersed``,
``interior_gradient`` (the gradient in the slab of the bulk porosity: with ``darcy_velocity`` and
``fluid_viscosity`` it gives the bulk permeability, :func:`analysis.gradient.permeability`)
``(gradient, time)``;
``terzaghi_stress_zz`` (Terzaghi's principle on the actual specimen), ``buoyant_weight_above``,
``excess_pore_pressure``, ``seepage_force_above``, ``love_weber_zz_by_centre``, ``layer_displacement``
``(gradient, layer, time)`` (definitions: :mod:`analysis.stress`); global
attributes ``critical_gradient_theory = (Gs - 1)(1 - n0)`` (Terzaghi; ``Gs = rho_s / rho_f``, ``n0`` the
measured initial porosity), ``porosity_initial``, ``particle_density``, ``fluid_density``,
``fluid_viscosity``, ``gravity`` and the runs' provenance.

All inputs must share the time axis, the layer count and (to 1% of a layer thickness) the initial layer
geometry — i.e. come from one packing and one output schedule — or the collect step refuses.

CLI: ``python -m analysis.collect --gradients 0.5 0.9 ... --inputs S1.nc S2.nc ... --out sweep.nc``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from analysis.stress import BED_DISPERSED_ATTRS

PER_TIME = ("bed_height", "measured_gradient", "darcy_velocity", "porosity", "lid_pressure")
# per (layer, time) in each stress file, stacked to (gradient, layer, time) with the stress file's
# units and long_name: Terzaghi on the actual specimen and the checks behind it (analysis/stress.py)
PER_LAYER = ("terzaghi_stress_zz", "buoyant_weight_above", "excess_pore_pressure", "seepage_force_above",
             "love_weber_zz_by_centre", "layer_displacement")
# per (layer, time) too, stacked when every stress file has them (stress files written before they
# existed lack them): the contact network of each layer (analysis/stress.py, contact_network)
OPTIONAL_PER_LAYER = ("coordination_number", "sliding_fraction")
SHARED_ATTRS = ("particle_density", "fluid_density", "fluid_viscosity", "gravity")
# what a stress file (analysis.stress) holds that collect reads first: a run file or another netCDF lacks them
STRESS_VARIABLES = ("effective_stress_zz", "layer_depth", "layer_top", "layer_bottom", "bed_height")


def _same_float(values: list[float], name: str, rtol: float = 1e-9) -> float:
    ref = values[0]
    for k, v in enumerate(values):
        if not np.isclose(v, ref, rtol=rtol, atol=0.0):
            raise ValueError(
                f"input {k} has {name} = {v!r}, input 0 has {ref!r}: the sweep mixes different scenes; "
                "collect only runs of one scene that differ in the gradient"
            )
    return float(ref)


def terzaghi_critical_gradient(particle_density: float, fluid_density: float, porosity: float) -> float:
    """Terzaghi's critical gradient ``i_c = (Gs - 1)(1 - n)``, ``Gs = rho_s / rho_f``."""
    return (particle_density / fluid_density - 1.0) * (1.0 - porosity)


def collect(gradients: list[float], datasets: list[xr.Dataset], names: list[str] | None = None) -> xr.Dataset:
    """Stack stress datasets (one per gradient) along a new ``gradient`` dimension."""
    names = names or [f"input {k}" for k in range(len(datasets))]
    if len(gradients) != len(datasets) or not datasets:
        raise ValueError(
            f"--gradients has {len(gradients)} values but --inputs has {len(datasets)} files; "
            "give one stress file per gradient, in the same order"
        )
    g = np.asarray(gradients, dtype=float)
    if len(np.unique(g)) != g.size:
        raise ValueError(f"gradients {list(g)} hold duplicates; each run needs its own gradient")
    order = np.argsort(g, kind="stable")
    g = g[order]
    datasets = [datasets[k] for k in order]
    names = [names[k] for k in order]

    ref = datasets[0]
    t_ref = np.asarray(ref["time"].values, dtype=float)
    tol_t = 1e-9 * max(1.0, float(np.abs(t_ref).max()) if t_ref.size else 1.0)
    for ds, name in zip(datasets, names, strict=True):
        t = np.asarray(ds["time"].values, dtype=float)
        if t.shape != t_ref.shape or np.any(np.abs(t - t_ref) > tol_t):
            raise ValueError(
                f"{name} has {t.size} output times [{t[0] if t.size else '-'} .. "
                f"{t[-1] if t.size else '-'}] s, {names[0]} has {t_ref.size} "
                f"[{t_ref[0]} .. {t_ref[-1]}] s: all runs of a sweep must share the output times "
                "(same duration and output interval)"
            )
        if ds.sizes["layer"] != ref.sizes["layer"]:
            raise ValueError(f"{name} has {ds.sizes['layer']} layers, {names[0]} has {ref.sizes['layer']}")
        missing = [v for v in ("effective_stress_zz", *PER_LAYER, *PER_TIME) if v not in ds.variables]
        if missing:
            raise ValueError(f"{name} lacks {missing}: not a stress file of this version of analysis.stress; "
                             "rerun the stress rule")
    depth = np.stack([ds["layer_depth"].values for ds in datasets])
    thickness = float(ref["layer_top"].values[0] - ref["layer_bottom"].values[0])
    spread = float((depth.max(axis=0) - depth.min(axis=0)).max())
    if spread > 0.01 * thickness:
        raise ValueError(
            f"the initial layer depths differ between runs by {spread:.3g} m (> 1% of the layer thickness "
            f"{thickness:.3g} m): the runs do not start from the same packing"
        )
    shared = {a: _same_float([float(ds.attrs[a]) for ds in datasets], a) for a in SHARED_ATTRS}

    def stack(name):
        return np.stack([np.asarray(ds[name].values, dtype=float) for ds in datasets])

    porosity = stack("porosity")
    porosity_initial = float(porosity[:, 0].mean())
    i_c = terzaghi_critical_gradient(shared["particle_density"], shared["fluid_density"], porosity_initial)

    def var(dims, data, units, long_name):
        return xr.Variable(dims, data, {"units": units, "long_name": long_name})

    out = xr.Dataset(
        {
            "effective_stress_zz": var(("gradient", "layer", "time"), stack("effective_stress_zz"), "Pa",
                                       ref["effective_stress_zz"].attrs["long_name"]),
            "layer_depth": var(("layer",), depth.mean(axis=0), "m",
                               "depth of the layer centre below the initial bed surface"),
            "layer_top": var(("layer",), np.mean([ds["layer_top"].values for ds in datasets], axis=0), "m",
                             "height of the layer top (initial specimen)"),
            "layer_bottom": var(("layer",), np.mean([ds["layer_bottom"].values for ds in datasets], axis=0),
                                "m", "height of the layer bottom (initial specimen)"),
            "bed_height": var(("gradient", "time"), stack("bed_height"), "m",
                              "bed height (surface minus bottom)"),
            "measured_gradient": var(("gradient", "time"), stack("measured_gradient"), "1",
                                     "hydraulic gradient measured across the bed"),
            "darcy_velocity": var(("gradient", "time"), stack("darcy_velocity"), "m s-1",
                                  "superficial (Darcy) velocity inside the bed"),
            "porosity": var(("gradient", "time"), porosity, "1", "bulk porosity of the bed interior"),
            **({"interior_gradient": var(("gradient", "time"), stack("interior_gradient"), "1",
                                         ref["interior_gradient"].attrs["long_name"])}
               if all("interior_gradient" in ds.variables for ds in datasets) else {}),
            "lid_pressure": var(("gradient", "time"), stack("lid_pressure"), "Pa",
                                ref["lid_pressure"].attrs["long_name"]),
            "bed_dispersed": xr.Variable(("gradient", "time"), np.stack([
                np.asarray(ds["bed_dispersed"].values, np.int8) if "bed_dispersed" in ds.variables
                else np.zeros(ds.sizes["time"], np.int8) for ds in datasets]), dict(BED_DISPERSED_ATTRS)),
            **{name: var(("gradient", "layer", "time"), stack(name), ref[name].attrs["units"],
                         ref[name].attrs["long_name"])
               for name in (*PER_LAYER, *(n for n in OPTIONAL_PER_LAYER
                                          if all(n in ds.variables for ds in datasets)))},
        },
        coords={
            "gradient": ("gradient", g, {"units": "1",
                                         "long_name": "configured hydraulic gradient across the bed"}),
            "layer": ("layer", np.asarray(ref["layer"].values),
                      {"units": "1", "long_name": "layer number (1 = top)"}),
            "time": ("time", t_ref, {"units": "s", "long_name": "simulated time"}),
        },
    )
    out.attrs.update(
        critical_gradient_theory=i_c,
        critical_gradient_definition="(Gs - 1)(1 - porosity_initial), Gs = particle_density / fluid_density",
        porosity_initial=porosity_initial,
        layer_depth_spread_m=spread,
        **shared,
        # the grains' mean diameter [m] (for Kozeny-Carman), where every stress file states it
        **({"mean_diameter": _same_float([float(ds.attrs["mean_diameter"]) for ds in datasets],
                                         "mean_diameter")}
           if all("mean_diameter" in ds.attrs for ds in datasets) else {}),
        run_config_sha256=" ".join(str(ds.attrs.get("run_config_sha256", "")) for ds in datasets),
        run_code_version=" ".join(sorted({str(ds.attrs.get("run_code_version", "")) for ds in datasets})),
        stress_code_version=" ".join(sorted({str(ds.attrs.get("code_version", "")) for ds in datasets})),
        bed_definition=str(ref.attrs.get("bed_definition", "")),
        porosity_definition=str(ref.attrs.get("porosity_definition", "")),
        layer_assignment=str(ref.attrs.get("layer_assignment", "")),
        stress_estimator=str(ref.attrs.get("stress_estimator", "")),
        terzaghi_definition=str(ref.attrs.get("terzaghi_definition", "")),
        # what each seepage run warned about (solver.coupling.run), by gradient; {} when none did
        run_warnings=json.dumps({f"{gk:g}": w for gk, ds in zip(g, datasets, strict=True)
                                 if (w := json.loads(str(ds.attrs.get("run_warnings", "[]"))))}),
    )
    return out


def write_sweep(gradients: list[float], inputs: list[str | os.PathLike], out_path: str | os.PathLike,
                profile_time: float | None = None, sweep_config: str | os.PathLike | None = None) -> Path:
    """Collect ``inputs`` into ``out_path``. ``profile_time`` [s] (the sweep's
    ``analysis.profile_time_s``): stored as the attribute ``profile_time_s``, the default time of the
    plots and of :mod:`analysis.floors`; it must be one of the output times. ``sweep_config``: the
    resolved sweep config (YAML, the Snakefile's ``config/sweep.yaml``), stored whole in the
    provenance attribute ``config_json`` (and so in ``config_sha256``)."""
    from analysis.plots import select_time
    from solver.io.netcdf import write_netcdf_atomic

    for p in inputs:
        if not Path(p).is_file():
            raise ValueError(f"stress file {str(p)!r} does not exist: run the stress rule for its gradient "
                             "first (snakemake -j2)")
    from solver.io.netcdf import require_netcdf

    datasets = []
    try:
        for p in inputs:
            try:
                require_netcdf(p, "netCDF stress file (analysis.stress writes one)")
            except ValueError as exc:
                raise ValueError(f"{p}: {exc}") from None
            with xr.open_dataset(p, decode_times=False, decode_timedelta=False) as ds:
                missing = [v for v in STRESS_VARIABLES if v not in ds]
                if missing:
                    raise ValueError(f"{p} lacks {missing}: not a stress file of analysis.stress (a run "
                                     "file? run `python -m analysis.stress RUN.nc --out STRESS.nc` first)")
                datasets.append(ds.load())
        sweep = collect(list(gradients), datasets, [str(p) for p in inputs])
    finally:
        for ds in datasets:
            ds.close()
    if profile_time is not None:
        t = np.asarray(sweep["time"].values, dtype=float)
        try:
            k = select_time(t, float(profile_time))
        except ValueError as exc:
            raise ValueError(f"analysis.profile_time_s: {exc}".replace("--time ", "")) from None
        sweep.attrs["profile_time_s"] = float(t[k])
    config = {
        "analysis": "collect",
        "profile_time_s": None if profile_time is None else float(profile_time),
        "gradients": [float(x) for x in sweep["gradient"].values],
        "run_config_sha256": sweep.attrs["run_config_sha256"].split(),
    }
    if sweep_config is not None:
        import yaml

        try:
            config["sweep"] = yaml.safe_load(Path(sweep_config).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"--sweep-config {str(sweep_config)!r} cannot be read as YAML ({exc})") from None
    return write_netcdf_atomic(sweep, out_path, config=config)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.collect", description=__doc__.splitlines()[0])
    parser.add_argument("--gradients", type=float, nargs="+", required=True,
                        help="hydraulic gradient of each input, in the order of --inputs")
    parser.add_argument("--inputs", nargs="+", required=True, help="stress netCDF files (analysis.stress)")
    parser.add_argument("--out", required=True, help="sweep netCDF to write (e.g. results/sweep.nc)")
    parser.add_argument("--profile-time", type=float, default=None,
                        help="output time [s] the plots and floors use by default (attribute profile_time_s)")
    parser.add_argument("--sweep-config", default=None,
                        help="the resolved sweep config (YAML) to store in the provenance attributes")
    args = parser.parse_args(argv)
    from solver.io.outputs import output_problem

    if (problem := output_problem(args.out, example="sweep.nc")) is not None:
        parser.error(f"--out {problem}")
    try:
        path = write_sweep(args.gradients, args.inputs, args.out, args.profile_time, args.sweep_config)
    except (OSError, ValueError) as exc:  # a usage error: one line naming the cause, no traceback
        parser.error(str(exc))
    with xr.open_dataset(path, decode_times=False) as ds:
        print(json.dumps({"out": str(path), "gradients": ds.sizes["gradient"], "times": ds.sizes["time"],
                          "critical_gradient_theory": float(ds.attrs["critical_gradient_theory"])}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
