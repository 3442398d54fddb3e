"""Measured limits from the stability map and the accuracy cases.

``measured_limits`` reads the edges off the records (results/limits_measured.json, with the detail);
``solver_table`` turns them into THE table the units module loads (solver/limits_measured.json): every
limit of :class:`solver.limits.LimitTable`, measured where a case measures it, else the literature
value, each with its source.
"""

from __future__ import annotations

import math

from solver.limits import LITERATURE

__all__ = ["measured_limits", "solver_table"]


def _smallest_passing(values_ok: dict[float, bool]):
    """Smallest value v such that v and every larger value pass (None if the largest fails)."""
    best = None
    for v in sorted(values_ok, reverse=True):
        if not values_ok[v]:
            break
        best = v
    return best


def _crossing(xs, errs, criterion):
    """Largest x where the error (increasing with x) still meets the criterion: log-log interpolation
    between the last grid point meeting it and the first missing it; None if the first point misses."""
    pts = sorted(zip(xs, errs, strict=True))
    if not pts or pts[0][1] > criterion:
        return None
    for (x0, e0), (x1, e1) in zip(pts, pts[1:], strict=False):
        if e1 > criterion:
            if e0 <= 0:
                return x0
            w = math.log(criterion / e0) / math.log(e1 / e0)
            return math.exp(math.log(x0) + w * math.log(x1 / x0))
    return pts[-1][0]


def measured_limits(records: list[dict], criteria) -> dict:
    by = {}
    for r in records:
        by.setdefault(r["case"], []).append(r)
    out: dict = {"literature_limits": LITERATURE.as_dict(), "criteria": criteria.model_dump()}
    umax = LITERATURE.max_lattice_velocity  # a literature (accuracy) bound: the map does not move it
    for coll in ("BGK", "TRT"):
        runs = [r for r in by.get("stability_lbm", []) if r["settings"]["collision"] == coll]
        if not runs:
            continue
        per_u = {}
        for u in sorted({r["settings"]["velocity"] for r in runs}):
            ok = {r["settings"]["tau_minus_half"]: not r["unstable"]
                  for r in runs if r["settings"]["velocity"] == u}
            t = _smallest_passing(ok)
            per_u[str(u)] = None if t is None else 0.5 + t
        ok = {}
        for r in runs:
            if r["settings"]["velocity"] <= umax + 1e-12:
                t = r["settings"]["tau_minus_half"]
                ok[t] = ok.get(t, True) and not r["unstable"]
        t = _smallest_passing(ok)
        out[f"tau_min_{coll.lower()}"] = None if t is None else 0.5 + t
        out[f"tau_min_{coll.lower()}_by_velocity"] = per_u
        out[f"tau_min_{coll.lower()}_note"] = (
            f"smallest tau on the grid stable for every lattice velocity <= {umax} (max_lattice_velocity), "
            f"{runs[0]['settings']['size']}^3 Taylor-Green, {runs[0]['settings']['steps']} steps; a grid "
            "value, so the true edge lies between it and the next smaller grid tau")
    dem = by.get("stability_dem", [])
    if dem:
        ok = {r["settings"]["steps_per_contact"]: not r["unstable"] for r in dem}
        out["dem_steps_per_contact_stable"] = _smallest_passing(ok)
        ok = {r["settings"]["steps_per_contact"]: r["error"] <= criteria.dem_energy_error for r in dem}
        out["dem_steps_per_contact_energy"] = _smallest_passing(ok)
    rest = by.get("restitution", [])
    if rest:
        ok = {r["settings"]["steps_per_contact"]: r["error"] <= criteria.restitution_error for r in rest}
        out["dem_steps_per_contact_restitution"] = _smallest_passing(ok)
        out["restitution_error_by_steps_per_contact"] = {
            str(r["settings"]["steps_per_contact"]): r["error"] for r in rest}
    keys = ("dem_steps_per_contact_energy", "dem_steps_per_contact_restitution")
    cands = [out[k] for k in keys if out.get(k) is not None]
    if len(cands) == len(keys):  # accurate on both counts
        out["min_dem_steps_per_contact"] = max(cands)
    drag = by.get("drag", [])
    if drag:
        worst, best = {}, {}
        for r in drag:
            d = r["settings"]["cells_per_diameter"]
            worst[d] = max(worst.get(d, 0.0), r["error"])
            best[d] = min(best.get(d, math.inf), r["error"])
        ok = {d: e <= criteria.drag_error for d, e in worst.items()}
        out["min_cells_per_diameter"] = _smallest_passing(ok)
        out["min_cells_per_diameter_note"] = (
            f"smallest grid resolution from which every measured setting meets drag error <= "
            f"{criteria.drag_error} (Zick & Homsy, uncalibrated radius; the array's box is a whole number of "
            "cells, so a nominal 6 is realised as 6.2)")
        out["drag_worst_error_by_cells_per_diameter"] = {str(k): v for k, v in sorted(worst.items())}
        out["drag_best_error_by_cells_per_diameter"] = {str(k): v for k, v in sorted(best.items())}
    chan = by.get("pressure_channel", [])
    if chan:
        xs = [r["settings"]["density_variation"] for r in chan]
        edge = _crossing(xs, [r["error"] for r in chan], criteria.darcy_error)
        out["max_density_variation"] = None if edge is None else float(f"{edge:.2g}")
        out["max_density_variation_note"] = (
            f"drho/rho at which the Darcy velocity error reaches {criteria.darcy_error} (log-log "
            f"interpolation, {edge:.4g}, given to two figures); channel between two pressure faces" if edge
            else "the smallest grid drho/rho already misses the criterion")
        out["darcy_error_by_density_variation"] = {str(r["settings"]["density_variation"]): r["error"]
                                                   for r in chan}
        out["gradient_error_by_density_variation"] = {
            str(r["settings"]["density_variation"]): r["gradient_error"] for r in chan}
    sub = by.get("coupled_substeps", [])
    if sub:  # not a limit of the table: the DEM floor (min_dem_steps_per_contact) already covers it
        out["coupled_error_by_dem_substeps"] = {
            str(r["settings"]["substeps"]): {"error": r["error"], "unstable": r["unstable"],
                                             "dem_steps_per_contact": r.get("dem_steps_per_contact")}
            for r in sub}
    return out


MEASURED_BY = {
    "tau_min_bgk": "stability_lbm (Taylor-Green, BGK): smallest stable grid tau, u <= max_lattice_velocity",
    "tau_min_trt": "stability_lbm (Taylor-Green, TRT): smallest stable grid tau, u <= max_lattice_velocity",
    "max_density_variation": "pressure_channel: drho/rho where the Darcy velocity error reaches "
                             "criteria.darcy_error = {darcy_error:g}",
    "min_dem_steps_per_contact": "stability_dem + restitution: energy error <= {dem_energy_error:g} and "
                                 "restitution error <= {restitution_error:g}",
    "min_cells_per_diameter": "drag (Zick & Homsy): every setting within drag_error = {drag_error:g}",
}


def solver_table(measured: dict, records: list[dict] = ()) -> dict:
    """The table solver/limits.py loads: ``{"limits": {name: {"value", "source"}}}`` for every limit,
    and ``planner_points``: the measured points of the cases a scene's accuracy target plans on."""
    from analysis.accuracy.plan import TARGET_CASES

    keys = ("case", "settings", "error", "wall_s", "cell_updates", "unstable")
    points = [{k: r[k] for k in keys} for r in records if r["case"] in TARGET_CASES.values()]
    crit = measured["criteria"]
    table = {}
    for name, lit in LITERATURE.as_dict().items():
        value = measured.get(name)
        if name in MEASURED_BY and value is not None:
            table[name] = {"value": value, "source": "measured: " + MEASURED_BY[name].format(**crit)}
        else:
            table[name] = {"value": lit, "source": "literature (solver/limits.py docstring)"}
    return {"generated_by": "snakemake -j2 accuracy (workflow/accuracy.smk, rule accuracy_solver_limits)",
            "criteria": crit, "limits": table, "planner_points": points}
