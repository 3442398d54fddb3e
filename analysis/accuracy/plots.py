"""Error against cost with the Pareto front (one panel per case) and the stability map."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

from analysis.accuracy.plan import cost_of, pareto_front  # noqa: E402

__all__ = ["pareto_plot", "stability_map"]

ACCURACY_CASES = ("drag", "permeability", "poiseuille", "restitution")
TITLES = {"drag": "periodic-array drag (Zick & Homsy)", "permeability": "packed bed k (Kozeny-Carman)",
          "poiseuille": "Poiseuille (body force)",
          "restitution": "DEM restitution"}
_KEYS = {"drag": ("precision", "weighting", "solid_fraction"), "permeability": ("weighting",),
         "poiseuille": ("collision", "stencil"),
         "restitution": ("steps_per_contact",)}


def pareto_plot(records, path):
    cases = [c for c in ACCURACY_CASES if any(r["case"] == c for r in records)]
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.6), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        pts = [r for r in records if r["case"] == case]
        cost = cost_of(case)
        groups = {}
        for p in pts:
            key = ", ".join(str(p["settings"][k]) for k in _KEYS[case])
            groups.setdefault(key, []).append(p)
        for key, g in sorted(groups.items()):
            ax.scatter([p[cost] for p in g], [max(p["error"], 1e-12) for p in g], s=18, label=key)
        front = pareto_front(pts, cost)
        ax.step([p[cost] for p in front], [max(p["error"], 1e-12) for p in front], where="post", color="k",
                lw=1, label="Pareto front")
        ax.scatter([p[cost] for p in front], [max(p["error"], 1e-12) for p in front], s=60,
                   facecolors="none", edgecolors="k")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("wall time [s]" if cost == "wall_s" else
                      ("particle updates" if case == "restitution" else "cell updates"))
        ax.set_ylabel("relative error")
        ax.set_title(TITLES[case], fontsize=9)
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def stability_map(records, path):
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.2))
    axes = axes.ravel()
    for ax, coll in zip(axes[:2], ("BGK", "TRT"), strict=True):
        runs = [r for r in records if r["case"] == "stability_lbm" and r["settings"]["collision"] == coll]
        styles = ((False, "o", "tab:green", "stable"), (True, "x", "tab:red", "unstable"))
        for unstable, mk, col, lab in styles:
            sel = [r for r in runs if r["unstable"] == unstable]
            ax.scatter([r["settings"]["tau_minus_half"] for r in sel],
                       [r["settings"]["velocity"] for r in sel], marker=mk, c=col, s=40, label=lab)
        ax.set_xscale("log")
        ax.set_xlabel("tau - 1/2")
        ax.set_ylabel("lattice velocity u")
        n = runs[0]["settings"]["size"] if runs else 0
        ax.set_title(f"{coll}: Taylor-Green {n}^3", fontsize=9)
        ax.legend(fontsize=7)
    ax = axes[2]
    dem = sorted((r for r in records if r["case"] == "stability_dem"),
                 key=lambda r: r["settings"]["steps_per_contact"])
    if dem:
        n = np.array([r["settings"]["steps_per_contact"] for r in dem])
        e = np.array([min(max(r["error"], 1e-12), 1e3) for r in dem])
        bad = np.array([r["unstable"] for r in dem])
        ax.plot(n, e, "k-", lw=0.8)
        ax.scatter(n[~bad], e[~bad], c="tab:green", label="stable")
        ax.scatter(n[bad], e[bad], c="tab:red", marker="x", label="blow-up (clipped at 1e3)")
        ax.axvline(np.pi / 2, ls=":", c="grey", label="Verlet limit pi/2")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks([1.5, 2, 3, 5, 10, 20, 50], ["1.5", "2", "3", "5", "10", "20", "50"])
        ax.set_xlabel("steps per contact time t_c / dt")
        ax.set_ylabel("energy error max|E-E0|/KE0")
        ax.set_title("DEM elastic gas", fontsize=9)
        ax.legend(fontsize=7)
    _density_panel(axes[3], [r for r in records if r["case"] == "pressure_channel"])
    _substeps_panel(axes[4], [r for r in records if r["case"] == "coupled_substeps"])
    axes[5].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def _density_panel(ax, runs):
    """Error caused by drho/rho between two pressure faces, with the table's limit."""
    from solver.limits import LIMITS

    runs = sorted(runs, key=lambda r: r["settings"]["density_variation"])
    if not runs:
        ax.axis("off")
        return
    x = np.array([r["settings"]["density_variation"] for r in runs])
    ax.plot(x, [r["error"] for r in runs], "o-", label="Darcy velocity error")
    ax.plot(x, [max(r["gradient_error"], 1e-7) for r in runs], "s-", label="pressure gradient error")
    ax.plot(x, x / 2, "k:", lw=0.8, label="drho / (2 rho) (mean excess density)")
    ax.axvline(LIMITS.max_density_variation, c="tab:red", ls="--", lw=0.8, label="max_density_variation")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("imposed drho/rho (pressure drop / (rho c_s^2))")
    ax.set_ylabel("relative error vs drho/rho -> 0")
    s = runs[0]["settings"]
    shape = f"{s['length']}x{s['height']}, {s['collision']}"
    ax.set_title(f"channel between pressure faces ({shape})", fontsize=9)
    ax.legend(fontsize=7)


def _substeps_panel(ax, runs):
    """Coupled trajectory error against DEM substeps per LBM step."""
    runs = sorted(runs, key=lambda r: r["settings"]["substeps"])
    if not runs:
        ax.axis("off")
        return
    n = np.array([r["settings"]["substeps"] for r in runs])
    e = np.array([min(max(r["error"], 1e-7), 1e3) for r in runs])
    bad = np.array([r["unstable"] for r in runs])
    ax.plot(n, e, "k-", lw=0.8)
    ax.scatter(n[~bad], e[~bad], c="tab:green", label="stable")
    ax.scatter(n[bad], e[bad], c="tab:red", marker="x", label="blew up")
    for r in runs:
        ax.annotate(f"{r['dem_steps_per_contact']:.2g}", (r["settings"]["substeps"], max(r["error"], 1e-7)),
                    fontsize=6, xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks(n, [str(k) for k in n])
    ax.set_xlabel("DEM substeps per LBM step (labels: steps per contact time)")
    ax.set_ylabel("max |z - z_ref| / d")
    ref = runs[0]["settings"]["reference_substeps"]
    ax.set_title(f"settling sphere hits the floor (coupled; ref. {ref} substeps)", fontsize=9)
    ax.legend(fontsize=7)
