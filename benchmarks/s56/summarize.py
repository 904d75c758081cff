"""Session 56's GPU figures, from the files its calls brought back (benchmarks/s56/call*/):

    python benchmarks/s56/summarize.py

1. every benchmarks.gpu row: cold compile split into lowering and XLA, XLA's time per second of
   lowering (lowering is pure Python, so it times the host's CPU at that moment), the steady call
   and env steps/s, with the XLA_FLAGS the row added to the GPU default and the Python probe timed
   before it (rows.sh); rows whose files did not come back from the printed lines (stdout.txt);
   then the default's spread and the flat layout against the default rows of its own call;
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


_PRINTED = re.compile(r"^(\d+)_(\w+) rc=0 .*?(?:cpu probe ([\d.]+) s)?:\s+\|? ?2048 \| (gpim_\w+) \| (\d+) \| ([\d.]+) \| ([\d.]+)")


def rows():
    """Every row: from its JSON where the call brought it back, else from the call's printed line
    (``stdout.txt``: total compile, call and env steps/s only). ``setting``: the tag's letters
    (A default, L flat layout, G GEMM rewrite threshold, D A with the autotune dumps, B autotune
    backends; next_gpu.sh)."""
    out = []
    for call_dir in sorted(glob.glob(os.path.join(HERE, "call*"))):
        call = os.path.basename(call_dir)
        printed = {}
        if os.path.exists(os.path.join(call_dir, "stdout.txt")):
            for line in open(os.path.join(call_dir, "stdout.txt")):
                m = _PRINTED.match(line)
                if m:
                    printed[f"{m.group(1)}_{m.group(2)}"] = m.groups()
        tags = sorted({os.path.basename(f)[:-5] for f in glob.glob(os.path.join(call_dir, "*.json"))} | set(printed),
                      key=lambda t: int(t.split("_")[0]))
        for tag in tags:
            probe = float(printed[tag][2]) if tag in printed and printed[tag][2] else None
            r = {"call": call, "tag": tag, "setting": tag.split("_", 1)[1], "probe_s": probe}
            path = os.path.join(call_dir, tag + ".json")
            if os.path.exists(path):
                d = json.load(open(path))
                (name, row), = d["rows"].items()
                r.update(row=name, lower_s=row["lower_s"], xla_s=row["compile_s"], total_s=row["compile_total_s"],
                         call_s=row["steady_call_s"], env_steps_per_s=row["env_steps_per_s"],
                         extra_flags=d["device"]["xla_flags"].split(DEFAULT_HEAD)[0].strip())
            else:
                _, _, _, name, sps, total, call_s = printed[tag]
                r.update(row=name, lower_s=None, xla_s=None, total_s=float(total), call_s=float(call_s),
                         env_steps_per_s=float(sps), extra_flags="(printed line only)")
            out.append(r)
    return out


def comparisons(rs) -> dict:
    """The default's cold compiles (A rows), and each L row against the A rows of its own call."""
    a = [r["total_s"] for r in rs if r["setting"] == "A"]
    out = {"A_total_s": {"n": len(a), "min": round(min(a), 1), "max": round(max(a), 1), "mean": round(sum(a) / len(a), 1)},
           "A_xla_per_lower": [round(r["xla_s"] / r["lower_s"], 2) for r in rs if r["setting"] == "A" and r["lower_s"]],
           "L_against_same_call_A": []}
    for r in rs:
        if r["setting"] not in ("L", "GL"):
            continue
        same = [x for x in rs if x["call"] == r["call"] and x["setting"] == "A"]
        low = [x["lower_s"] for x in same if x["lower_s"]]
        mean_call = sum(x["call_s"] for x in same) / len(same)
        out["L_against_same_call_A"].append({
            "row": f"{r['call']}/{r['tag']}", "lower_s": round(r["lower_s"], 1), "A_lower_s": [round(x, 1) for x in low],
            "call_longer_than_A_mean_pct": round(100 * (r["call_s"] / mean_call - 1), 1)})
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
    best_us = sorted(round(min(g.values()) / 1000, 1) for g in gemms)
    return {"modules": log_text.count("codegen_options_fingerprint"), "fusions_timed": len(profs),
            "gemm_best_triton_us": {"min": best_us[0], "p10": best_us[len(best_us) // 10],
                                    "p90": best_us[(9 * len(best_us)) // 10], "max": best_us[-1]},
            "fusion_names": dict(kinds.most_common(6)), "candidates_by_backend": dict(backends),
            "gemm_fusions_with_triton_candidates": len(gemms),
            "gemm_fusions_by_triton_candidates": {str(k): v for k, v in sorted(collections.Counter(len(g) for g in gemms).items())},
            "best_single_configs": single}


def main():
    rs = rows()
    print("| call / row | setting | added XLA_FLAGS | probe s | cold compile s (lower + XLA) | XLA s / lower s | steady call s | env steps/s |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for r in rs:
        split = f" ({r['lower_s']:.1f} + {r['xla_s']:.1f})" if r["lower_s"] else ""
        ratio = f"{r['xla_s'] / r['lower_s']:.2f}" if r["lower_s"] else "—"
        probe = f"{r['probe_s']:.3f}" if r["probe_s"] else "—"
        print(f"| {r['call']}/{r['tag']} | {r['setting']} | {r['extra_flags'] or '—'} | {probe} | {r['total_s']:.1f}{split} | "
              f"{ratio} | {r['call_s']:.3f} | {r['env_steps_per_s']:,.0f} |")
    for k, v in comparisons(rs).items():
        print(k, json.dumps(v))
    log = os.path.join(HERE, "call3_dump", "gemm_logs.txt.gz")
    with gzip.open(log, "rt") as f:
        census = autotune_census(f.read())
    res = gzip.open(os.path.join(HERE, "call3_dump", "gemm_results.txt.gz"), "rt").read()
    census["results_entries_by_winner"] = dict(collections.Counter(
        re.findall(r"optimal_config \{\s*backend: (\w+)", res)))
    print(json.dumps(census, indent=1, default=str))


if __name__ == "__main__":
    main()
