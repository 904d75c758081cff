"""Paired ratios of one ``experiments.mujoco`` result, with a bootstrap over its goals.

``experiments.mujoco`` scores every policy on the same N goal trajectories (``metric_II[name]
["per_goal"]`` in its JSON), so GPIM's ratio to a baseline can be resampled goal by goal:

    python -m experiments.paired_ratio experiments/results/halfcheetah/gpu_s37_time_input_h25/mujoco.json

prints, for each baseline, mean(GPIM) / mean(baseline), a 95% percentile interval of that ratio
over goals resampled with replacement (the same goals for both, fixed seed), and the fraction of
goals on which GPIM is closer. The interval is over goals of one run only, not over seeds.
Given several results (one per seed), it also prints each policy's metric II and GPIM's ratio to
each baseline as mean ± 95% Student-t half-width over the runs:

    python -m experiments.paired_ratio RUN_SEED0/mujoco.json RUN_SEED1/mujoco.json RUN_SEED2/mujoco.json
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


def over_seeds(results: list[dict], policy: str = "gpim") -> dict:
    """Over runs (``metric_II`` dicts, one per seed): {"metric_II": {name: [mean, ±]},
    "ratio": {baseline: [mean, ±]}, "n": runs}; ± is the 95% Student-t half-width (0 for one run)."""
    from experiments.fetch_table import mean_ci

    names = [n for n in results[0] if all(n in r for r in results)]
    if policy not in names:
        raise ValueError(f"no {policy!r} row in every run; common rows are {names}")
    mean = {n: [float(np.mean(r[n]["per_goal"])) for r in results] for n in names}
    return {"n": len(results),
            "metric_II": {n: list(mean_ci(v)) for n, v in mean.items()},
            "ratio": {n: list(mean_ci(np.asarray(mean[policy]) / np.asarray(v)))
                      for n, v in mean.items() if n != policy}}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("result", nargs="+", help="experiments.mujoco JSONs (mujoco.json), one per seed")
    p.add_argument("--policy", default="gpim")
    p.add_argument("--n-boot", type=int, default=10_000)
    args = p.parse_args(argv)
    runs = []
    for path in args.result:
        with open(path) as f:
            runs.append(json.load(f)["metric_II"])
    for path, rows in zip(args.result, runs):
        if len(runs) > 1:
            print(path)
        res = paired_ratios(rows, args.policy, args.n_boot)
        for name, r in res.items():
            print(f"{args.policy} / {name}: {r['ratio']:.3f}  (95% over goals {r['ci95'][0]:.3f}–{r['ci95'][1]:.3f}; "
                  f"closer on {r['frac_closer']:.0%} of goals)")
        if len(runs) == 1:
            print(json.dumps(res))
    if len(runs) > 1:
        seeds = over_seeds(runs, args.policy)
        print(f"over {seeds['n']} runs (mean ± 95% Student-t half-width):")
        for name, (m, h) in seeds["metric_II"].items():
            print(f"  metric II {name}: {m:.4g} ± {h:.2g}")
        for name, (m, h) in seeds["ratio"].items():
            print(f"  {args.policy} / {name}: {m:.3f} ± {h:.3f}")
        print(json.dumps(seeds))


if __name__ == "__main__":
    main()
