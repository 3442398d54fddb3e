"""Benchmark records say what they were measured on (CPU, cores, Numba/LLVM), so figures from
different machines or compiler releases are never compared blind."""

from __future__ import annotations

import json
import subprocess
import sys

import numba


def test_stream_json_record_names_the_machine_and_compiler():
    cmd = [sys.executable, "-m", "solver.bench", "stream", "--json", "--mib", "16", "--threads", "1"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rec = json.loads(out.strip().splitlines()[-1])
    assert rec["update_gbs"] > 0
    m = rec["machine"]
    assert m["numba"] == numba.__version__ and m["cores"] >= 1 and m["cpu"]


def test_lbmpy_peer_failure_names_its_cause_and_the_fix():
    """A peer that gives no figure says why (it printed "None" before), and the known case -- a peer
    script built for AVX-512 on a CPU without it -- names the fix."""
    from solver.bench.lbm import peer_failure

    gcc = ("Traceback (most recent call last):\n    raise JitError(\n"
           "pystencils.jit.error.JitError: Compilation failed: C++ compiler terminated with an error.\n"
           "avx512fintrin.h:6331:1: error: inlining failed in call to 'always_inline' '_mm512_loadu_ps'\n")
    why = peer_failure(gcc, 1, flags={"avx", "avx2", "fma"})
    assert why.startswith("exit status 1: pystencils.jit.error.JitError: Compilation failed")
    assert "--lbmpy-script" in why and "AVX-512" in why
    assert "--lbmpy-script" not in peer_failure(gcc, 1, flags={"avx2", "avx512f"})
    assert peer_failure("", 3, flags=set()) == "exit status 3, no output"
    assert peer_failure("ModuleNotFoundError: No module named 'lbmpy'\n", 1, flags=set()).endswith(
        "No module named 'lbmpy'")


def test_lbm_bench_psm_chunk_fraction_on_a_row_shorter_than_a_chunk():
    """A lattice whose rows are shorter than the kernel's 8-cell chunk still reports the fraction of
    chunks holding solid (it was the mean of an empty slice: a RuntimeWarning and NaN in the record)."""
    import warnings

    from solver.bench.lbm import run_case

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        rec = run_case(5, "D3Q19", "BGK", "float32", True, 1, 2, 1.0, layout="slab")
    # slab: the cells with z < 0.3 * 5 (z = 0, 1) of every row, so every (short) row's one chunk holds solid
    assert rec["psm_chunk_fraction"] == 1.0
    assert 0.0 < rec["psm_fraction"] < 1.0


def test_lbm_bench_pairs_each_psm_case_with_the_plain_runs_of_its_rounds():
    """The PSM / plain ratio is read from runs interleaved in rounds (one plain and one PSM run per
    round), not from cases timed minutes apart: each PSM record carries the per-round ratios and their
    median, and the bytes a PSM cell update moves are the plain ones plus its slots' traffic only."""
    import statistics

    from solver.bench.lbm import PSM_FLOOR, run_group

    recs = run_group(12, "D3Q15", "BGK", "float32", [(0, None), (1, "blobs"), (1, "slab")], 3, 2, 10.0)
    plain, blobs, slab = recs
    assert not plain["psm"] and "psm_over_plain" not in plain
    for r in (blobs, slab):
        runs = r["psm_over_plain_runs"]
        assert len(runs) == 3 and all(v > 0 for v in runs)
        assert r["psm_over_plain"] == round(statistics.median(runs), 3)
        assert r["psm_over_plain_floor"] == PSM_FLOOR
        # per slot: B (4 B), its cell read twice (2 x 8 B), u_s and the exchange (2 x 3 x 4 B)
        extra = r["psm_fraction"] * (4 + 16 + 24)
        assert abs(r["bytes_per_cell"] - (plain["bytes_per_cell"] + extra)) < 0.06
