"""Two variants of ``experiments.sweep`` compared seed by seed: mean of each, and the paired
difference (B − A) with its 95% Student-t half-width over seeds.

    python -m experiments.sweep_pairs experiments/results/nav2d/s42_update_order/sweep.json seq par

Variants are named ``<name>_s<seed>`` in the sweep (``seq_s0``, ``par_s0``, ...); the seeds used
are those both variants have.
"""

from __future__ import annotations

import argparse
import json
import re

import numpy as np

from experiments.fetch_table import mean_ci

METRICS = ("eval_distance", "delta_r_eval", "delta_r_train")


def pairs(sweep: dict, a: str, b: str) -> dict:
    """``{metric: {a: [...], b: [...], "seeds": [...], "diff": (mean, half-width)}}``."""
    seeds = {name: {int(m.group(1)) for k in sweep if (m := re.fullmatch(rf"{re.escape(name)}_s(\d+)", k))} for name in (a, b)}
    common = sorted(seeds[a] & seeds[b])
    if len(common) < 2:
        raise SystemExit(f"sweep_pairs: need >= 2 seeds that both {a!r} and {b!r} ran, found {common}")
    out = {}
    for metric in METRICS:
        va = np.array([sweep[f"{a}_s{s}"][metric] for s in common])
        vb = np.array([sweep[f"{b}_s{s}"][metric] for s in common])
        out[metric] = {a: va.tolist(), b: vb.tolist(), "seeds": common, "diff": mean_ci(vb - va)}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep_json")
    ap.add_argument("a")
    ap.add_argument("b")
    args = ap.parse_args(argv)
    with open(args.sweep_json) as f:
        res = pairs(json.load(f), args.a, args.b)
    print(f"| metric | {args.a} (mean) | {args.b} (mean) | {args.b} − {args.a}, paired, 95% over seeds |")
    print("|---|---:|---:|---:|")
    for metric, r in res.items():
        d, h = r["diff"]
        print(f"| {metric} | {np.mean(r[args.a]):.4f} | {np.mean(r[args.b]):.4f} | {d:+.4f} ± {h:.4f} |")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
