"""Per-seed table and mean ± 95% CI (Student t over seeds) of colour_shape runs.

    python -m experiments.colour_shape_seeds experiments/results/colour_shape/session24/uniform_s*

Reads each RUN/colour_shape.json (written by ``experiments.colour_shape``) and prints, per run, its
seed and every success figure it holds (``code/all``, ``code/blue_circle``, ...), then their
mean ± 95% CI over the runs.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from experiments.ablation import ci95


def load(run: str) -> tuple:
    with open(os.path.join(run, "colour_shape.json")) as f:
        d = json.load(f)
    with open(os.path.join(run, "config.json")) as f:
        seed = json.load(f).get("seed")
    return seed, {k: float(v["success"]) for k, v in d["success"].items()}


def main(runs) -> dict:
    if not runs:
        raise SystemExit("usage: python -m experiments.colour_shape_seeds RUN [RUN ...]")
    rows = [(r, *load(r)) for r in runs]
    keys = sorted({k for _, _, s in rows for k in s})
    print("| run | seed | " + " | ".join(keys) + " |")
    print("|---|---:|" + "---:|" * len(keys))
    for r, seed, s in rows:
        print(f"| {r} | {seed} | " + " | ".join(f"{s[k]:.2f}" if k in s else "—" for k in keys) + " |")
    out = {}
    for k in keys:
        v = np.array([s[k] for _, _, s in rows if k in s])
        out[k] = {"n": int(len(v)), "mean": float(v.mean()), "ci95": ci95(v)}
    print("| **mean ± 95% CI** | " + str(len(rows)) + " | "
          + " | ".join(f"**{out[k]['mean']:.2f} ± {out[k]['ci95']:.2f}**" for k in keys) + " |")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
