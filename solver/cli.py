"""``python -m solver {check,pack,run}`` — the command line.

Every failure a user can cause (a bad scene, a missing file, an unstable run) ends with exit status 2
and a message naming the field, the value, the broken limit and a fix; never a traceback. ``check``
also takes a sweep config (validated as the Snakefile reads it; the numerics its runs share) and a
packing config; ``pack`` takes a sweep config's packing; ``run`` refuses both, saying what runs them.
"""

from __future__ import annotations

import argparse
import json
import sys

from solver.config import ConfigError, PackingConfig, load_scene, load_yaml, validate
from solver.units import derive_numerics, render_table

EXIT_INVALID = 2


def is_sweep_config(data: dict) -> bool:
    """A sweep config (solver/sweep.py: gradients, packing, column, ...) rather than a scene (domain,
    particles, ...): the keys only a sweep has, and no scene's domain."""
    return "domain" not in data and bool({"gradients", "column"} & set(data))


def packing_part(data: dict) -> dict | None:
    """The packing config in ``data`` (a PackingConfig's keys, or a file of one top-level ``pack:``, as
    ``pack`` takes), else None."""
    if "pack" in data and isinstance(data["pack"], dict) and len(data) == 1:
        return data["pack"]
    return data if "domain" not in data and {"n_particles", "diameter_m"} <= set(data) else None


def cmd_check_sweep(args: argparse.Namespace, data: dict) -> int:
    """``check`` on a sweep config: validate it as Snakemake does when it reads it, and print the numerics
    of the scene every run shares (the largest gradient's, on the bed estimated before the pack)."""
    from solver.sweep import gradient_id, load_sweep

    cfg = load_sweep(data, source=f"{args.scene}: ")
    scene = cfg.estimated_scene()
    num = derive_numerics(scene)
    h = cfg.estimated_bed_height_m()
    i_max = cfg.largest_gradient()
    if args.json:
        print(json.dumps({"sweep": cfg.model_dump(mode="json"), "estimated_bed_height_m": h,
                          "scene": scene.model_dump(mode="json"), "numerics": num.as_dict()}, indent=2))
        return 0
    ramp = "" if cfg.ramp is None else f", a ramp run to i = {cfg.ramp.gradient_to}"
    print(f"sweep {cfg.study!r} ({args.scene}): OK: {len(cfg.gradients)} gradients "
          f"({', '.join(str(g) for g in cfg.gradients)}){ramp}, results in {cfg.output_dir}/")
    print(f"numerics every run shares: the seep scene at the largest gradient i = {i_max}, on the bed's "
          f"height estimated at porosity 0.4 ({h:.4g} m); after the pack, `python -m solver check "
          f"{cfg.output_dir}/runs/{gradient_id(max(cfg.gradients))}/scene.yaml` (any run's scene: they share "
          f"the time step) gives them on the packed bed")
    print(render_table(num))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from solver.coupling.run import check_placement

    data = load_yaml(args.scene)
    if is_sweep_config(data):
        return cmd_check_sweep(args, data)
    if packing_part(data) is not None:
        cfg = validate(PackingConfig, packing_part(data), source=f"{args.scene}: ")
        if args.json:
            print(json.dumps({"packing": cfg.model_dump(mode="json")}, indent=2))
        else:
            print(f"packing config ({args.scene}): OK: {cfg.n_particles} spheres of {cfg.diameter_m} m in a "
                  f"{' x '.join(f'{b:g}' for b in cfg.box_m)} m box; pack it with `python -m solver pack "
                  f"{args.scene} --out bed.nc` (no fluid, so no numerics to derive)")
        return 0
    scene = load_scene(args.scene)  # accuracy targets are planned into the numerics here
    num = derive_numerics(scene)
    check_placement(scene)  # the spheres inside the particle box, as `run` refuses them
    plan = []
    if scene.accuracy is not None:
        from analysis.accuracy.plan import PLANNER_TABLE, describe_plan

        table = f"solver/{PLANNER_TABLE.name}"
        plan = [f"numerics chosen for the accuracy targets (planner, measured table {table}):",
                *describe_plan(scene.accuracy.targets(), scene.numerics)]
    if args.json:
        print(json.dumps({"scene": scene.model_dump(mode="json"), "numerics": num.as_dict(), "plan": plan},
                         indent=2))
    else:
        print(f"scene {scene.name!r} ({args.scene}): OK")
        if plan:
            print("\n".join(plan))
        print(render_table(num))
    return 0


def check_output(path: str, flag: str = "--out", folder: bool = False, example: str = "run.nc") -> None:
    """Refuse, before any work, an output that could not be written at the end (solver.io.outputs)."""
    from solver.io.outputs import output_problem

    problem = output_problem(path, folder=folder, example=example)
    if problem is not None:
        raise ConfigError([f"{flag} {problem}"])


def _not_a_scene(path: str, data: dict) -> None:
    """Refuse a sweep or packing config where a scene is wanted, saying how to run it instead."""
    if packing_part(data) is not None:
        raise ConfigError([f"{path} is a packing config, not a scene: pack it with `python -m solver pack "
                           f"{path} --out bed.nc`; a scene names the bed in particles.packing_file"])
    if is_sweep_config(data):
        out = data.get("output_dir", "results")
        raise ConfigError([
            f"{path} is a sweep config (gradients, packing, column), not a scene: run the sweep with "
            f"`snakemake -j2 --configfile {path}`, or one of its runs with `python -m solver run "
            f"{out}/runs/<i>/scene.yaml` once `snakemake -j2 --configfile {path} {out}/runs/<i>/scene.yaml` "
            f"has written that scene (`python -m solver check {path}` checks the sweep)"])


def cmd_pack(args: argparse.Namespace) -> int:
    from solver.packing import pack_from_config

    data = load_yaml(args.config)
    if packing_part(data) is not None:
        data = packing_part(data)
    if is_sweep_config(data):  # a sweep config: its bed (the Snakefile's pack rule packs the same)
        from solver.sweep import load_sweep

        cfg = load_sweep(data, source=f"{args.config}: ").packing
    else:
        cfg = validate(PackingConfig, data, source=f"{args.config}: ")
    check_output(args.out, example="packing.nc")
    pack_from_config(cfg, args.out, threads=args.threads)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from solver.coupling.run import run_scene

    _not_a_scene(args.scene, load_yaml(args.scene))
    scene = load_scene(args.scene)  # the input's errors first, then the outputs'
    if args.checkpoint_every is not None and args.checkpoint is None:
        raise ConfigError([f"--checkpoint-every {args.checkpoint_every:g} without --checkpoint: there is no "
                           "checkpoint file to write; add --checkpoint FILE (or drop --checkpoint-every)"])
    check_output(args.out)
    if args.checkpoint is not None:
        check_output(args.checkpoint, "--checkpoint", example="checkpoint.nc")
    if args.paraview is not None:
        check_output(args.paraview, "--paraview", folder=True)
    run_scene(scene, args.out, threads=args.threads, checkpoint=args.checkpoint,
              checkpoint_interval_s=args.checkpoint_every, paraview_dir=args.paraview)
    return 0


def threads_count(text: str) -> int:
    """``--threads N``: a whole number >= 1 (0 or less used to fall back to the default silently)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of threads") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: needs at least 1 thread (the cores to use, e.g. 2)")
    return n


def wall_seconds(text: str) -> float:
    """``--checkpoint-every S``: wall seconds >= 0 (0: a checkpoint at every step)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not v >= 0:  # also NaN
        raise argparse.ArgumentTypeError(f"{v}: the wall seconds between checkpoints must be >= 0 (0: every "
                                         "step)")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m solver", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check", help="validate a scene (or a sweep config) and print its derived numerics")
    c.add_argument("scene", help="scene YAML, or a sweep config (config/config.yaml and the like)")
    c.add_argument("--json", action="store_true", help="print the resolved scene and numerics as JSON")
    c.set_defaults(func=cmd_check)
    p = sub.add_parser("pack", help="gravity-deposit a bed of spheres (no fluid solve)")
    p.add_argument("config", help="packing YAML (a PackingConfig, a file with a top-level 'pack:', or a "
                   "sweep config: its packing)")
    p.add_argument("--out", required=True, help="packing netCDF to write")
    p.add_argument("--threads", type=threads_count, default=None)
    p.set_defaults(func=cmd_pack)
    r = sub.add_parser("run", help="run a scene (LBM-PSM-DEM) and write a run netCDF")
    r.add_argument("scene")
    r.add_argument("--out", required=True)
    r.add_argument("--threads", type=threads_count, default=None)
    r.add_argument("--checkpoint", default=None, help="checkpoint file: resume from it, update it")
    r.add_argument("--checkpoint-every", type=wall_seconds, default=None, metavar="SECONDS",
                   help="wall seconds between checkpoints (default 600 or $SANDBOIL_CHECKPOINT_INTERVAL; 0: "
                   "every step); needs --checkpoint")
    r.add_argument("--paraview", default=None, metavar="DIR",
                   help="also write ParaView files (particles + fluid field) at every output time")
    r.set_defaults(func=cmd_run)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "threads", None):
        import numba

        most = numba.config.NUMBA_NUM_THREADS
        if args.threads > most:  # said, not silent: the run's speed depends on it
            print(f"note: --threads {args.threads} is more than the {most} threads Numba has here "
                  f"(NUMBA_NUM_THREADS); running on {most}", file=sys.stderr)
        numba.set_num_threads(min(args.threads, most))
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"error: {args.command}: invalid input:\n{exc}", file=sys.stderr)
        return EXIT_INVALID
    except RuntimeError as exc:
        from solver.coupling.run import RunError

        if not isinstance(exc, RunError):
            raise
        print(f"error: {args.command}: the run stopped: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
