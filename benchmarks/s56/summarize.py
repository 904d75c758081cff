"""Session 56's GPU figures, from the files its calls brought back (benchmarks/s56/call*/):

    python benchmarks/s56/summarize.py

1. every benchmarks.gpu row: cold compile split into lowering and XLA, XLA's time per second of
   lowering (lowering is pure Python, so it times the host's CPU at that moment), the steady call
   and env steps/s, with the XLA_FLAGS the row added to the GPU default;
2. XLA's autotuner log of call 3 (``--xla_gpu_dump_autotune_logs_to``): the fusions it timed, the
   candidates per backend, and for the GEMM fusions how far the best single Triton config is from
   each fusion's own best.
"""

from __future__ import annotations

import collections
import glob
import gzip
import json
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_HEAD = "--xla_gpu_command_buffer"  # the GPU default's first flag (gpim_jax.xla_flags)


def rows():
    out = []
    for path in sorted(glob.glob(os.path.join(HERE, "call*", "*.json"))):
        d = json.load(open(path))
        extra = d["device"]["xla_flags"].split(DEFAULT_HEAD)[0].strip()
        for name, r in d["rows"].items():
            out.append({"file": os.path.relpath(path, HERE), "row": name, "lower_s": r["lower_s"],
                        "xla_s": r["compile_s"], "total_s": r["compile_total_s"],
                        "call_s": r["steady_call_s"], "env_steps_per_s": r["env_steps_per_s"],
                        "extra_flags": extra, "gpu": d["device"]["device_kind"]})
    return out


def autotune_census(log_text: str) -> dict:
    profs = log_text.split("instruction_profiles {")[1:]
    backends, kinds = collections.Counter(), collections.Counter()
    gemms = []  # per GEMM fusion: {triton config: ns}
    for p in profs:
        h = re.search(r'hlo_text: "(.*)"', p)
        text = h.group(1) if h else ""
        name = re.match(r"%([a-z_]+?)(?:\.\d+)? =", text)
        kinds[name.group(1) if name else "?"] += 1
        cands = re.split(r"config_profiles \{", p)[1:]
        triton = {}
        for c in cands:
            backends[re.search(r"backend: (\w+)", c).group(1)] += 1
            m = re.search(r"triton \{\s*block_m: (\d+)\s*block_n: (\d+)\s*block_k: (\d+)\s*(?:split_k: \d+\s*)?"
                          r"num_stages: (\d+)\s*num_warps: (\d+)", c)
            ns = re.search(r"nanos: (\d+)", c)
            if m and ns:
                triton[m.groups()] = int(ns.group(1))
        if "gemm_fusion" in text and triton:
            gemms.append(triton)
    # the Triton config tried on most GEMM fusions, and its time over theirs at their own best
    common = collections.Counter(k for g in gemms for k in g)
    single = []
    for cfg, n in common.most_common(5):
        on = [g for g in gemms if cfg in g]
        single.append({"config (m, n, k, stages, warps)": "/".join(cfg), "fusions": n,
                       "time / best": round(sum(g[cfg] for g in on) / sum(min(g.values()) for g in on), 3)})
    return {"modules": log_text.count("codegen_options_fingerprint"), "fusions_timed": len(profs),
            "fusion_names": dict(kinds.most_common(6)), "candidates_by_backend": dict(backends),
            "gemm_fusions_with_triton_candidates": len(gemms),
            "gemm_fusions_by_triton_candidates": {str(k): v for k, v in sorted(collections.Counter(len(g) for g in gemms).items())},
            "best_single_configs": single}


def main():
    print("| file | row | added XLA_FLAGS | cold compile s (lower + XLA) | XLA s / lower s | steady call s | env steps/s |")
    print("|---|---|---|---:|---:|---:|---:|")
    for r in rows():
        print(f"| {r['file']} | {r['row']} | {r['extra_flags'] or '—'} | {r['total_s']:.1f} ({r['lower_s']:.1f} + "
              f"{r['xla_s']:.1f}) | {r['xla_s'] / r['lower_s']:.2f} | {r['call_s']:.3f} | {r['env_steps_per_s']:,.0f} |")
    log = os.path.join(HERE, "call3_dump", "gemm_logs.txt.gz")
    with gzip.open(log, "rt") as f:
        census = autotune_census(f.read())
    res = gzip.open(os.path.join(HERE, "call3_dump", "gemm_results.txt.gz"), "rt").read()
    census["results_entries_by_winner"] = dict(collections.Counter(
        re.findall(r"optimal_config \{\s*backend: (\w+)", res)))
    print(json.dumps(census, indent=1, default=str))


if __name__ == "__main__":
    main()
