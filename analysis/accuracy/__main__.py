"""python -m analysis.accuracy {run,collect,solver-limits,plot,choose}: the steps of workflow/accuracy.smk."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from analysis.accuracy.cases import CASES, run_grid
from analysis.accuracy.config import load_accuracy


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.accuracy")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run every point of one case")
    r.add_argument("case", choices=sorted(CASES))
    r.add_argument("--config", default="config/accuracy.yaml")
    r.add_argument("--collision", help="stability_lbm only: restrict to one collision")
    r.add_argument("--out", required=True)
    c = sub.add_parser("collect", help="case JSONs -> accuracy.nc + limits_measured.json")
    c.add_argument("inputs", nargs="+")
    c.add_argument("--config", default="config/accuracy.yaml")
    c.add_argument("--out", required=True)
    c.add_argument("--limits", required=True)
    t = sub.add_parser("solver-limits", help="limits_measured.json -> the table solver/limits.py loads")
    t.add_argument("measured")
    t.add_argument("--table", default="results/accuracy.nc",
                   help="accuracy.nc: its target cases' points go to the planner")
    t.add_argument("--out", required=True)
    p = sub.add_parser("plot", help="accuracy.nc -> Pareto chart and stability map")
    p.add_argument("table")
    p.add_argument("--pareto", required=True)
    p.add_argument("--stability", required=True)
    h = sub.add_parser("choose", help="cheapest measured numerics meeting a target error")
    h.add_argument("table")
    h.add_argument("--case", required=True)
    h.add_argument("--target", type=float, required=True)
    h.add_argument("--cost", choices=["wall_s", "cell_updates"], help="default: per case")
    a = ap.parse_args(argv)
    try:
        return _dispatch(a)
    except (OSError, ValueError) as exc:  # a missing or unreadable input: one line, no traceback
        print(f"error: python -m analysis.accuracy {a.cmd}: {exc}", file=sys.stderr)
        return 2


def _dispatch(a) -> int:
    if a.cmd == "run":
        cfg = load_accuracy(a.config)
        if a.collision:
            cfg = cfg.model_copy(update={"stability_lbm": cfg.stability_lbm.model_copy(
                update={"collision": [a.collision]})})
        recs = run_grid(a.case, cfg, log=lambda s: print(s, flush=True))
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(recs, indent=1, default=float))
    elif a.cmd == "collect":
        from analysis.accuracy.limits import measured_limits
        from analysis.accuracy.table import write_table

        cfg = load_accuracy(a.config)
        recs = [r for f in a.inputs for r in json.loads(Path(f).read_text())]
        write_table(recs, a.out, config=cfg.model_dump())
        Path(a.limits).write_text(json.dumps(measured_limits(recs, cfg.criteria), indent=1) + "\n")
    elif a.cmd == "solver-limits":
        from analysis.accuracy.limits import solver_table
        from analysis.accuracy.table import load_table

        table = solver_table(json.loads(Path(a.measured).read_text()), load_table(a.table))
        Path(a.out).write_text(json.dumps(table, indent=1) + "\n")
    elif a.cmd == "plot":
        from analysis.accuracy.plots import pareto_plot, stability_map
        from analysis.accuracy.table import load_table

        recs = load_table(a.table)
        pareto_plot(recs, a.pareto)
        stability_map(recs, a.stability)
    else:
        from analysis.accuracy.plan import choose

        pick = choose(a.table, a.case, a.target, a.cost)
        print(json.dumps(pick["settings"], sort_keys=True))
        print(pick["reason"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
