"""Figures of the sand-boiling sweep from ``results/sweep.nc`` (matplotlib, Agg backend).

* ``bed_height.png`` — bed height against time for each gradient (the paper's Fig. 5); hollow circles
  mark outputs where the grains no longer form a bed, triangles those where grains press on the DEM lid;
* ``stress_profile.png`` — layer effective stress against depth at one time, with Terzaghi's
  line ``sigma'_zz(z) = (i_c - i) gamma_w z`` (``gamma_w = rho_f g``; the buoyant unit weight is
  ``gamma' = (Gs - 1)(1 - n) gamma_w = i_c gamma_w``), clipped at zero (the paper's Fig. 6), and
  Terzaghi's principle on the actual specimen (``terzaghi_stress_zz``, crosses, clipped at zero);
* ``stress_vs_gradient.png`` — ``sigma'_zz / (gamma' z)`` per layer against i, with ``1 - i/i_c`` and i_c;
* ``expansion_vs_gradient.png`` — ``H(t)/H(0) - 1`` against i (triangles: the bed presses on the lid then);
* ``gradient_and_darcy.png`` — measured gradient and Darcy velocity against time (run diagnostics);
* ``report.md`` — the numbers behind the figures and the physics floors of issue 6 item 5
  (:mod:`analysis.floors`): per layer the stress against Terzaghi on the specimen (the floor, 15 %) and
  against the line, the bed expansion, and the solver check seepage force = pore-pressure drop.

CLI: ``python -m analysis.plots results/sweep.nc --outdir results/plots [--time 10]`` (default time:
the sweep's ``profile_time_s``, else the last output).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

plt.rcParams.update({"font.size": 11, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110})


def select_time(time: np.ndarray, wanted: float | None) -> int:
    """Index of the output time nearest ``wanted`` (default: the last); refuse a time off the record."""
    if wanted is None:
        return time.size - 1
    spacing = float(np.min(np.diff(time))) if time.size > 1 else 0.0
    k = int(np.argmin(np.abs(time - wanted)))
    if abs(time[k] - wanted) > 0.5 * spacing + 1e-9 * max(1.0, abs(wanted)):
        raise ValueError(
            f"--time {wanted} s is not on the record [{time[0]:.4g}, {time[-1]:.4g}] s (output every "
            f"{spacing:.4g} s); pick a time inside it"
        )
    return k


# dark-to-bright without a pale end, so every gradient stays visible on white
GRADIENT_CMAP = ListedColormap(plt.get_cmap("plasma")(np.linspace(0.0, 0.85, 256)))


def gradient_norm(g: np.ndarray) -> BoundaryNorm:
    """One colour band per gradient of the sweep, evenly spread over the colour map: a sweep is dense
    near i_c, and colours linear in i would make neighbouring gradients there look alike."""
    v = np.unique(np.asarray(g, dtype=float))
    if v.size == 1:
        edges = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        edges = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return BoundaryNorm(edges, ncolors=256)


def _colorbar(fig, ax, cmap, norm, i_c, g):
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    cb = fig.colorbar(sm, ax=ax, pad=0.06, ticks=np.unique(g), spacing="uniform")
    cb.ax.set_yticklabels([f"{x:.3g}" for x in np.unique(g)])
    cb.set_label("hydraulic gradient i [-]")
    if norm.vmin <= i_c <= norm.vmax:  # between the bands of the gradients around it
        cb.ax.axhline(i_c, color="k", lw=1.5)
        # left of the bar: the tick labels on its right would overlap a label there
        cb.ax.text(-0.25, i_c, r"$i_c$", transform=cb.ax.get_yaxis_transform(), va="center", ha="right")
    return cb


def make_plots(sweep: xr.Dataset, outdir: str | os.PathLike, time: float | None = None) -> list[Path]:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    g = np.asarray(sweep["gradient"].values, dtype=float)
    t = np.asarray(sweep["time"].values, dtype=float)
    layers = np.asarray(sweep["layer"].values)
    depth = np.asarray(sweep["layer_depth"].values, dtype=float)
    i_c = float(sweep.attrs["critical_gradient_theory"])
    gamma_w = float(sweep.attrs["fluid_density"]) * float(sweep.attrs["gravity"])
    gamma_buoyant = i_c * gamma_w
    k = select_time(t, time)
    t_k = t[k]
    H = np.asarray(sweep["bed_height"].values, dtype=float)
    sigma = np.asarray(sweep["effective_stress_zz"].values, dtype=float)
    terzaghi = np.asarray(sweep["terzaghi_stress_zz"].values, dtype=float)
    cmap = GRADIENT_CMAP
    norm = gradient_norm(g)
    paths = []

    # Fig. 5 of the paper: bed height over time
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    dispersed = (np.asarray(sweep["bed_dispersed"].values, dtype=bool) if "bed_dispersed" in sweep.variables
                 else np.zeros(H.shape, dtype=bool))
    for n, gi in enumerate(g):
        ax.plot(t, 100 * H[n], color=cmap(norm(gi)), lw=1.8, label=f"i = {gi:.3g}")
        if dispersed[n].any():  # no bed: the extent of the solid (analysis/bed.py)
            ax.plot(t[dispersed[n]], 100 * H[n][dispersed[n]], "o", mfc="none", color=cmap(norm(gi)), ms=6)
    at_lid = (np.asarray(sweep["lid_pressure"].values, dtype=float) > 0.0 if "lid_pressure" in sweep.variables
              else np.zeros(H.shape, dtype=bool))
    for n, gi in enumerate(g):
        if at_lid[n].any():  # the bed is confined from here on: its height no longer measures expansion
            ax.plot(t[at_lid[n]], 100 * H[n][at_lid[n]], "v", color=cmap(norm(gi)), ms=5)
    marker = (ax.plot([], [], "o", mfc="none", color="0.3", label="grains dispersed: extent of the solid")
              if dispersed.any() else [])
    marker += (ax.plot([], [], "v", color="0.3", ms=5, label="grains press on the lid (headroom spent)")
               if at_lid.any() else [])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("bed height H [cm]")
    ax.set_title(f"Bed height under upward seepage ($i_c$ = {i_c:.3f})")
    _colorbar(fig, ax, cmap, norm, i_c, g)
    if marker:  # the colour bar names the gradients (one band each); the legend explains the markers
        ax.legend(handles=marker, fontsize=8, loc="upper left")
    paths.append(_save(fig, outdir / "bed_height.png"))

    # Fig. 6 of the paper: effective stress against depth, with Terzaghi
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    h0 = float(sweep["layer_top"].values[0] - sweep["layer_bottom"].values[-1])
    z_line = np.linspace(0.0, h0, 50)
    for n, gi in enumerate(g):
        c = cmap(norm(gi))
        ax.plot(sigma[n, :, k], 100 * depth, "o-", color=c, lw=1.6, ms=6, label=f"i = {gi:.3g}")
        ax.plot(np.maximum(0.0, (i_c - gi) * gamma_w * z_line), 100 * z_line, "--", color=c, lw=1.0)
        ax.plot(np.maximum(0.0, terzaghi[n, :, k]), 100 * depth, "x", color=c, ms=8, mew=1.8)
    ax.plot([], [], "k--", lw=1.0, label=r"Terzaghi $(i_c - i)\,\gamma_w z$")
    ax.plot([], [], "kx", ms=8, mew=1.8, label=r"Terzaghi on the specimen $\sigma_v - u$")
    ax.invert_yaxis()
    ax.set_xlabel(r"vertical effective stress $\sigma'_{zz}$ [Pa]")
    ax.set_ylabel("depth below initial bed surface z [cm]")
    ax.set_title(f"Layer effective stress at t = {t_k:.3g} s")
    ax.legend(fontsize=8, ncol=2 if g.size > 5 else 1, loc="upper right")
    _colorbar(fig, ax, cmap, norm, i_c, g)
    paths.append(_save(fig, outdir / "stress_profile.png"))

    # normalised effective stress against i, per layer
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    lcmap = plt.get_cmap("viridis")
    markers = "osD^v<>ph*"
    for m, layer in enumerate(layers):
        ax.plot(g, sigma[:, m, k] / (gamma_buoyant * depth[m]), marker=markers[m % len(markers)], ls="-",
                color=lcmap(m / max(1, layers.size - 1)),
                label=f"layer {int(layer)} (z = {100 * depth[m]:.2g} cm)")
    gl = np.linspace(min(0.0, g.min()), max(g.max(), 1.2 * i_c), 100)
    ax.plot(gl, np.maximum(0.0, 1.0 - gl / i_c), "k--", lw=1.2, label=r"Terzaghi $1 - i/i_c$")
    ax.axvline(i_c, color="k", lw=1.0, ls=":")
    ax.text(i_c, 0.97, r" $i_c$", transform=ax.get_xaxis_transform(), ha="left", va="top")
    ax.set_xlabel("hydraulic gradient i [-]")
    ax.set_ylabel(r"$\sigma'_{zz} / (\gamma' z)$ [-]")
    ax.set_title(f"Normalised effective stress at t = {t_k:.3g} s " + r"($\gamma' = i_c \gamma_w$)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, outdir / "stress_vs_gradient.png"))

    # bed expansion against i
    expansion = H[:, k] / H[:, 0] - 1.0
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(g, 100 * expansion, "o-", color="C3", lw=1.6)
    if at_lid[:, k].any():  # confined by the lid at this time: the height does not measure expansion
        ax.plot(g[at_lid[:, k]], 100 * expansion[at_lid[:, k]], "v", color="k", ms=8, ls="none",
                label="grains press on the lid (headroom spent)")
        ax.legend(fontsize=8, loc="upper left")
    ax.axvline(i_c, color="k", lw=1.0, ls=":")
    ax.text(i_c, 0.97, r" $i_c$", transform=ax.get_xaxis_transform(), ha="left", va="top")
    ax.axhline(0.0, color="0.4", lw=0.8)
    ax.set_xlabel("hydraulic gradient i [-]")
    ax.set_ylabel(r"bed expansion $H/H_0 - 1$ [%]")
    ax.set_title(f"Bed expansion at t = {t_k:.3g} s")
    paths.append(_save(fig, outdir / "expansion_vs_gradient.png"))

    # diagnostics: measured gradient and Darcy velocity
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for n, gi in enumerate(g):
        c = cmap(norm(gi))
        a1.plot(t, sweep["measured_gradient"].values[n], color=c, lw=1.5)
        a1.axhline(gi, color=c, lw=0.8, ls="--")
        a2.plot(t, 1000 * sweep["darcy_velocity"].values[n], color=c, lw=1.5)
    a1.set_ylabel("measured gradient across bed [-]")
    a1.set_title("Measured (solid) and configured (dashed) gradient")
    a2.set_ylabel("Darcy velocity q [mm/s]")
    a2.set_xlabel("time t [s]")
    _colorbar(fig, [a1, a2], cmap, norm, i_c, g)
    paths.append(_save(fig, outdir / "gradient_and_darcy.png"))

    paths.append(_report(sweep, outdir / "report.md", k, i_c, gamma_w, expansion))
    return paths


def _atomic(path: Path, write) -> Path:
    """Write through a temporary file in the same folder, then ``os.replace`` (no half-written file)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _save(fig, path: Path) -> Path:
    try:
        return _atomic(path, lambda tmp: fig.savefig(tmp, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)


def _report(sweep, path: Path, k: int, i_c: float, gamma_w: float, expansion: np.ndarray) -> Path:
    from analysis.floors import (
        ABOVE_FRACTION,
        BELOW_FRACTION,
        MAX_RESIDUAL_STRESS,
        TERZAGHI_TOLERANCE,
        evaluate,
    )

    t_k = float(sweep["time"].values[k])
    layers = [int(layer) for layer in sweep["layer"].values]
    rows = evaluate(sweep, t_k)
    seep = sweep["seepage_force_above"].values[:, :, k]
    pore = sweep["excess_pore_pressure"].values[:, :, k]
    by_centre = sweep["love_weber_zz_by_centre"].values[:, :, k]
    cols = " | ".join(f"L{layer}" for layer in layers)
    sep = "|" + "---|" * (2 + len(layers))

    def fmt(values):
        return " | ".join("-" if not np.isfinite(v) else f"{v:.3f}" for v in values)

    lines = [
        "# Sand-boiling sweep",
        "",
        f"- critical gradient (Terzaghi, measured initial porosity): i_c = {i_c:.4f}",
        f"- initial porosity n0 = {float(sweep.attrs['porosity_initial']):.4f}; "
        f"particle density {float(sweep.attrs['particle_density']):.6g} kg/m3; "
        f"fluid density {float(sweep.attrs['fluid_density']):.6g} kg/m3",
        f"- values at t = {t_k:.4g} s; gamma_w = {gamma_w:.6g} Pa/m; layers L1 (top) ... L{layers[-1]}",
        "",
        "## Physics floors (issue 6 item 5; analysis/floors.py)",
        "",
        f"Below i_c (i <= {BELOW_FRACTION} i_c = {BELOW_FRACTION * i_c:.4f}): |H/H0 - 1| < 0.5 % and every "
        f"layer's sigma'_zz within {100 * TERZAGHI_TOLERANCE:.0f} % of Terzaghi's principle on the actual "
        "specimen, sigma'_T = (buoyant weight of the solid above) - (excess pore pressure), layer means. "
        f"Above i_c (i >= {ABOVE_FRACTION} i_c = {ABOVE_FRACTION * i_c:.4f}): H/H0 - 1 >= 2 % and the "
        f"bed-mean sigma'_zz at most {100 * MAX_RESIDUAL_STRESS:.0f} % of its value without flow "
        "(sum gamma' z).",
        "",
        "| i | i / i_c | measured i | Darcy q [m/s] | H/H0 - 1 [%] | regime | floor |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, r in enumerate(rows):
        verdict = "met" if r.ok else "NOT MET: " + "; ".join(r.failures)
        verdict = "-" if r.regime == "transition" else verdict
        measured = float(sweep["measured_gradient"].values[n, k])
        lines.append(
            f"| {r.gradient:.4g} | {r.gradient / i_c:.3f} | {measured:.4f} "
            f"| {float(sweep['darcy_velocity'].values[n, k]):.4g} | {100 * expansion[n]:.3f} | {r.regime} "
            f"| {verdict} |"
        )
    lines += _permeability_lines(sweep, rows, k)
    lines += ["", "sigma'_zz / Terzaghi on the specimen (the floor: 1 +- 0.15 below i_c):", "",
              f"| i | regime | {cols} |", sep]
    lines += [f"| {r.gradient:.4g} | {r.regime} | {fmt(r.ratio_terzaghi)} |"
              for r in rows if r.regime != "above"]
    lines += ["", "sigma'_zz / Terzaghi's line (i_c - i) gamma_w z (uniform porosity and gradient; not the "
              "floor: the loose surface zone of a bed a few grains deep carries little head loss, and 15 % "
              "of the line asks the seepage force above each layer centre to match i gamma_w z within "
              "0.15 (i_c - i) / i, 1.7 % at 0.9 i_c); the bed mean, sum sigma'_k / sum (i_c - i) "
              "gamma_w z_k, is the line integrated over the bed:", "",
              f"| i | regime | {cols} | bed mean |", "|" + "---|" * (3 + len(layers))]
    lines += [f"| {r.gradient:.4g} | {r.regime} | {fmt(r.ratio_line)} | {fmt([r.bed_ratio_line])} |"
              for r in rows if r.regime != "above"]
    lines += ["", "sigma'_zz / gamma' z (its value without flow; Terzaghi: 0 above i_c), and [Pa]:", "",
              f"| i | regime | {cols} | sigma' [Pa] L1 ... |", "|" + "---|" * (3 + len(layers))]
    lines += [f"| {r.gradient:.4g} | {r.regime} | {fmt(r.stress / r.at_rest)} | "
              + ", ".join(f"{x:.1f}" for x in r.stress) + " |" for r in rows]
    lines += ["", "Checks behind the comparison:", "",
              "Seepage force on the grains above (DEM hydrodynamic force) / excess pore-pressure drop "
              "(fluid), layer means — 1 where the seepage force is distributed as the pressure gradient:", "",
              f"| i | {cols} |", "|" + "---|" * (1 + len(layers))]
    for n, r in enumerate(rows):
        if r.gradient > 0:
            lines.append(f"| {r.gradient:.4g} | {fmt(seep[n] / pore[n])} |")
    lines += ["", "Plain Love–Weber sum over the grains with centres in the layer / Terzaghi on the specimen "
              "(the estimator the slab weight replaces; analysis/stress.py):", "",
              f"| i | {cols} |", "|" + "---|" * (1 + len(layers))]
    for n, r in enumerate(rows):
        if r.regime == "below":
            lines.append(f"| {r.gradient:.4g} | {fmt(by_centre[n] / r.terzaghi)} |")
    # the contact network of each layer (analysis/stress.py, contact_network), when the sweep has it
    if "coordination_number" in sweep.variables:
        z_net = sweep["coordination_number"].values[:, :, k]
        lines += ["", "Contact network: grain-grain contacts per grain, and in brackets the share of contact "
                  "ends at the Coulomb limit |F_t| = mu F_n (sliding):", "",
                  f"| i | {cols} |", "|" + "---|" * (1 + len(layers))]
        slide = sweep["sliding_fraction"].values[:, :, k] if "sliding_fraction" in sweep.variables else None
        for n, r in enumerate(rows):
            cells = [f"{z_net[n, m]:.2f}" + (f" ({100 * slide[n, m]:.0f} %)" if slide is not None else "")
                     for m in range(len(layers))]
            lines.append(f"| {r.gradient:.4g} | " + " | ".join(cells) + " |")
    # outputs where grains press on the DEM lid (analysis/stress.py, lid_pressure)
    lines += ["", "## Bed against the lid", ""]
    if "lid_pressure" in sweep.variables:
        t_all = np.asarray(sweep["time"].values, dtype=float)
        lid = np.asarray(sweep["lid_pressure"].values, dtype=float)
        for n, r in enumerate(rows):
            if (lid[n] > 0).any():
                first = int(np.argmax(lid[n] > 0))
                lines.append(f"- i = {r.gradient:.4g}: grains press on the lid from t = {t_all[first]:.4g} s "
                             f"(lid pressure {lid[n, k]:.3g} Pa at t = {t_k:.4g} s): the column's headroom "
                             "is spent, the bed is confined and its height no longer measures expansion")
    if lines[-1] == "":
        lines.append("no grain reached the lid")
    # what the seepage runs warned about (solver.coupling.run; sweep attribute run_warnings)
    warned = json.loads(str(sweep.attrs.get("run_warnings", "{}")))
    lines += ["", "## Run warnings", ""]
    lines += [f"- i = {g}: {msg}" for g, msgs in warned.items() for msg in msgs] or ["none"]
    return _atomic(path, lambda tmp: tmp.write_text("\n".join(lines) + "\n"))


def _permeability_lines(sweep, rows, k: int) -> list[str]:
    """The bed's permeability below i_c against Kozeny-Carman (analysis/gradient.py, module docstring):
    in the interior (the slab of the bulk porosity) and over the whole bed, loose ends included."""
    from analysis.gradient import permeability
    from solver.units import kozeny_carman_permeability

    if "interior_gradient" not in sweep.variables or "mean_diameter" not in sweep.attrs:
        return []
    nu, g = float(sweep.attrs["fluid_viscosity"]), float(sweep.attrs["gravity"])
    d = float(sweep.attrs["mean_diameter"])
    out = ["", "## Permeability below i_c", "",
           "Darcy's law k = nu q / (g i) with the simulated viscosity nu = "
           f"{nu:.4g} m2/s; Kozeny-Carman d^2 n^3 / (180 (1 - n)^2) at the bulk porosity n of the bed "
           f"interior (one diameter off each end), d = {d:.4g} m. **Interior**: i from the slope of the "
           "excess pressure over that same slab, the like-for-like comparison. **Whole bed**: i from the "
           "manometers at the bed's ends, whose loose zones carry less head loss per height (not "
           "comparable with Kozeny-Carman at the bulk n).", "",
           "| i | interior i | q [m/s] | n | k interior [m2] | k / k_KC | whole bed: k / k_KC |",
           "|---|---|---|---|---|---|---|"]
    for n, r in enumerate(rows):
        if r.regime != "below" or r.gradient <= 0:
            continue
        q = float(sweep["darcy_velocity"].values[n, k])
        i_in = float(sweep["interior_gradient"].values[n, k])
        i_bed = float(sweep["measured_gradient"].values[n, k])
        por = float(sweep["porosity"].values[n, k])
        if min(i_in, i_bed) < 1e-6:  # no flow driven across this bed: k undefined
            continue
        k_kc = kozeny_carman_permeability(d, por)
        k_in = float(permeability(q, i_in, nu, g))
        k_bed = float(permeability(q, i_bed, nu, g))
        out.append(f"| {r.gradient:.4g} | {i_in:.4f} | {q:.4g} | {por:.4f} | {k_in:.4g} | {k_in / k_kc:.3f} "
                   f"| {k_bed / k_kc:.3f} |")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.plots", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", help="results/sweep.nc from analysis.collect")
    parser.add_argument("--outdir", required=True, help="folder for the PNGs and report.md")
    parser.add_argument("--time", type=float, default=None,
                        help="time [s] of the stress profile and expansion plots (default: the sweep's "
                             "profile_time_s, else the last output)")
    args = parser.parse_args(argv)
    from analysis.floors import default_time, load_sweep
    from solver.io.outputs import output_problem

    if (problem := output_problem(args.outdir, folder=True)) is not None:
        parser.error(f"--outdir {problem}")

    ds = load_sweep(parser, args.sweep)
    try:
        paths = make_plots(ds, args.outdir, default_time(ds) if args.time is None else args.time)
    except ValueError as exc:  # e.g. a --time off the record: one line, no traceback
        parser.error(str(exc))
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
