"""The sand-boiling study: pack once, seep at every hydraulic gradient, layer stresses, collect, plot.

    snakemake -j2                                   # the default sweep (config/config.yaml)
    snakemake -j2 --configfile config/paper.yaml    # the paper's scene (hours)

The config is validated by the pydantic models of solver/sweep.py when this file is parsed.
"""

import sys
from pathlib import Path

import yaml

from solver.config import ConfigError, dump_yaml
from solver.io.outputs import output_problem
from solver.sweep import GRADIENT_ID_REGEX, gradient_id, load_sweep, resolved_parts, write_if_changed


# the default sweep unless --configfile names another (not merged with it: a key left out of the
# other config must not silently take the default's value)
if not config:

    configfile: "config/config.yaml"



try:
    SWEEP = load_sweep(config, source="config: ")
except ConfigError as exc:
    sys.stderr.write(f"error: invalid sweep configuration:\n{exc}\n")
    raise SystemExit(2)
# the results folder, made now (the resolved config is written into it below): a file in its place, or
# a folder that cannot be made, is the config's error, not a traceback
_problem = output_problem(SWEEP.output_dir, folder=True)
if _problem is not None:
    sys.stderr.write(f"error: invalid sweep configuration:\n- config: output_dir {_problem}\n")
    raise SystemExit(2)

OUT = SWEEP.output_dir
IDS = [gradient_id(g) for g in SWEEP.gradients]
GRADIENT = dict(zip(IDS, SWEEP.gradients))

# the resolved pieces of the config each rule depends on: rewritten only when their content changes
for _name, _part in resolved_parts(SWEEP).items():
    write_if_changed(f"{OUT}/config/{_name}.yaml", dump_yaml(_part))
# the whole resolved sweep config, for the provenance of sweep.nc
write_if_changed(f"{OUT}/config/sweep.yaml", dump_yaml(SWEEP.model_dump(mode="json")))


report: "report/workflow.rst"


RAMP = SWEEP.ramp is not None  # the ramp run (ramp: in the config) is runs/ramp/, next to the gradients


wildcard_constraints:
    gid=rf"(?:{GRADIENT_ID_REGEX}|ramp)",


localrules:
    all,
    scene,
    ramp_scene,
    accuracy,
    accuracy_collect,
    accuracy_plots,


rule all:
    input:
        f"{OUT}/sweep.nc",
        f"{OUT}/plots/bed_height.png",
        *([f"{OUT}/ramp.nc", f"{OUT}/plots/stress_path.png"] if RAMP else []),


rule warmup:
    """Compile and cache every Numba kernel once, before parallel jobs race to the cache."""
    input:
        column=f"{OUT}/config/column.yaml",
    output:
        touch(f"{OUT}/.numba_cache_warm"),
    log:
        f"{OUT}/logs/warmup.log",
    threads: 2  # the LBM kernels compile in a child process while this one compiles the particle side
    shell:
        "NUMBA_NUM_THREADS={threads} python -m solver.warmup --column {input.column} --jobs {threads}"
        " > {log} 2>&1"


rule pack:
    """Gravity deposition of the bed (no fluid solve), once for every gradient."""
    input:
        config=f"{OUT}/config/packing.yaml",
        # not ancient(): a re-warmed cache reruns the pack (seconds), but with ancient() Snakemake 9 skips
        # the mtime check of the jobs below it (snakemake/snakemake#4166), and a changed column.yaml
        # would leave stale scenes
        warm=rules.warmup.output,
    output:
        f"{OUT}/packing.nc",
    log:
        f"{OUT}/logs/pack.log",
    benchmark:
        f"{OUT}/benchmarks/pack.tsv"
    threads: SWEEP.threads.pack
    shell:
        "NUMBA_NUM_THREADS={threads} python -m solver pack {input.config} --out {output} "
        "--threads {threads} > {log} 2>&1"


rule scene:
    """The seepage scene of one gradient: head difference i * H_bed across the column."""
    input:
        column=f"{OUT}/config/column.yaml",
        packing=rules.pack.output,
    output:
        f"{OUT}/runs/{{gid}}/scene.yaml",
    log:
        f"{OUT}/logs/scene_{{gid}}.log",
    wildcard_constraints:
        gid=GRADIENT_ID_REGEX,
    params:
        gradient=lambda wc: GRADIENT[wc.gid],
    shell:
        "python -m solver.sweep scene --column {input.column} --gradient {params.gradient} "
        "--packing {input.packing} --out {output} > {log} 2>&1"


rule ramp_scene:
    """The ramp run's scene: the bottom head rises linearly (ramp: in the config); seep and stress as
    for every gradient, in runs/ramp/."""
    input:
        column=f"{OUT}/config/column.yaml",
        ramp=f"{OUT}/config/ramp.yaml",
        packing=rules.pack.output,
    output:
        f"{OUT}/runs/ramp/scene.yaml",
    log:
        f"{OUT}/logs/scene_ramp.log",
    shell:
        "python -m solver.sweep ramp-scene --column {input.column} --ramp {input.ramp} "
        "--packing {input.packing} --out {output} > {log} 2>&1"


rule seep:
    """The LBM-PSM-DEM run; checkpoints outside its outputs and resumes when rerun."""
    input:
        scene=rules.scene.output,
        warm=rules.warmup.output,
    output:
        f"{OUT}/runs/{{gid}}/run.nc",
    log:
        f"{OUT}/logs/seep_{{gid}}.log",
    benchmark:
        f"{OUT}/benchmarks/seep_{{gid}}.tsv"
    params:
        checkpoint=f"{OUT}/checkpoints/{{gid}}.ckpt",
    threads: SWEEP.threads.seep
    resources:
        mem_mb=2000,
    shell:
        "NUMBA_NUM_THREADS={threads} python -m solver run {input.scene} --out {output} "
        "--threads {threads} --checkpoint {params.checkpoint} --checkpoint-every 60 > {log} 2>&1"


rule stress:
    """Five-layer Love-Weber stress, bed height, porosity, measured gradient, Darcy velocity."""
    input:
        rules.seep.output,
    output:
        f"{OUT}/runs/{{gid}}/stress.nc",
    log:
        f"{OUT}/logs/stress_{{gid}}.log",
    params:
        layers=SWEEP.analysis.layers,
    shell:
        "python -m analysis.stress {input} --layers {params.layers} --out {output} > {log} 2>&1"


rule collect:
    """All gradients into one dataset: results/sweep.nc."""
    input:
        stress=expand(f"{OUT}/runs/{{gid}}/stress.nc", gid=IDS),
        sweep_config=f"{OUT}/config/sweep.yaml",
    output:
        f"{OUT}/sweep.nc",
    log:
        f"{OUT}/logs/collect.log",
    params:
        gradients=" ".join(str(GRADIENT[i]) for i in IDS),
        profile=(f"--profile-time {SWEEP.analysis.profile_time_s}" if SWEEP.analysis.profile_time_s
                 else ""),
    shell:
        "python -m analysis.collect --gradients {params.gradients} --inputs {input.stress} --out {output} "
        "--sweep-config {input.sweep_config} {params.profile} > {log} 2>&1"


rule plots:
    """Bed height over time, stress profiles with Terzaghi's line, stress and expansion against i."""
    input:
        rules.collect.output,
    output:
        report(f"{OUT}/plots/bed_height.png", caption="report/bed_height.rst", category="Sweep"),
        report(f"{OUT}/plots/stress_profile.png", caption="report/stress_profile.rst", category="Sweep"),
        report(f"{OUT}/plots/stress_vs_gradient.png", caption="report/stress_vs_gradient.rst",
               category="Sweep"),
        report(f"{OUT}/plots/expansion_vs_gradient.png", caption="report/expansion_vs_gradient.rst",
               category="Sweep"),
    log:
        f"{OUT}/logs/plots.log",
    params:
        outdir=lambda wc, output: str(Path(output[0]).parent),
        time=f"--time {SWEEP.analysis.profile_time_s}" if SWEEP.analysis.profile_time_s else "",
    shell:
        "python -m analysis.plots {input} --outdir {params.outdir} {params.time} > {log} 2>&1"


rule ramp:
    """The ramp run's stress path (ramp.nc), its figure against the sweep's runs, and its onsets."""
    input:
        stress=f"{OUT}/runs/ramp/stress.nc",
        ramp=f"{OUT}/config/ramp.yaml",
        sweep=rules.collect.output,
    output:
        nc=f"{OUT}/ramp.nc",
        plot=report(f"{OUT}/plots/stress_path.png", caption="report/stress_path.rst", category="Ramp"),
        md=f"{OUT}/plots/ramp.md",
    log:
        f"{OUT}/logs/ramp.log",
    shell:
        "python -m analysis.ramp {input.stress} --ramp {input.ramp} --sweep {input.sweep} --out {output.nc} "
        "--plot {output.plot} --report {output.md} > {log} 2>&1"


# speed against accuracy (issue 7): `snakemake -j2 accuracy`
include: "workflow/accuracy.smk"
