"""Paired ratios of one ``experiments.mujoco`` result, with a bootstrap over its goals.

``experiments.mujoco`` scores every policy on the same N goal trajectories (``metric_II[name]
["per_goal"]`` in its JSON), so GPIM's ratio to a baseline can be resampled goal by goal:

    python -m experiments.paired_ratio experiments/results/halfcheetah/gpu_s37_time_input_h25/mujoco.json

prints, for each baseline, mean(GPIM) / mean(baseline), a 95% percentile interval of that ratio
over goals resampled with replacement (the same goals for both, fixed seed), and the fraction of
goals on which GPIM is closer. The interval is over goals of one run only, not over seeds.
"""
from __future__ import annotations

import argparse
import json

import numpy as np


def paired_ratios(metric_ii: dict, policy: str = "gpim", n_boot: int = 10_000, seed: int = 0) -> dict:
    """{baseline: {"ratio", "ci95": [lo, hi], "frac_closer"}} for every other policy in ``metric_ii``."""
    if policy not in metric_ii:
        raise ValueError(f"no {policy!r} row; rows are {sorted(metric_ii)}")
    g = np.asarray(metric_ii[policy]["per_goal"], dtype=np.float64)
    idx = np.random.default_rng(seed).integers(0, g.size, (n_boot, g.size))
    out = {}
    for name, row in metric_ii.items():
        if name == policy:
            continue
        b = np.asarray(row["per_goal"], dtype=np.float64)
        if b.shape != g.shape:
            raise ValueError(f"{name!r} has {b.size} goals, {policy!r} has {g.size}: not paired")
        boot = g[idx].mean(1) / b[idx].mean(1)
        out[name] = {"ratio": float(g.mean() / b.mean()),
                     "ci95": [float(v) for v in np.percentile(boot, [2.5, 97.5])],
                     "frac_closer": float((g < b).mean())}
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("result", help="an experiments.mujoco JSON (mujoco.json)")
    p.add_argument("--policy", default="gpim")
    p.add_argument("--n-boot", type=int, default=10_000)
    args = p.parse_args(argv)
    with open(args.result) as f:
        rows = json.load(f)["metric_II"]
    res = paired_ratios(rows, args.policy, args.n_boot)
    for name, r in res.items():
        print(f"{args.policy} / {name}: {r['ratio']:.3f}  (95% over goals {r['ci95'][0]:.3f}–{r['ci95'][1]:.3f}; "
              f"closer on {r['frac_closer']:.0%} of goals)")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
