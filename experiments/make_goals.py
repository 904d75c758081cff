"""Write N goal states drawn uniformly from an env's goal space to a .npy file.

    python -m experiments.make_goals --env nav2d --n 50 --seed 7 --out runs/goals_nav2d_50.npy
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import numpy as np

from envs import make_env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="nav2d")
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    env = make_env(args.env)
    goals = np.asarray(env.sample_goal_views(jax.random.PRNGKey(args.seed), args.n), np.float32)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    np.save(args.out, goals)
    print(f"wrote {goals.shape} goals to {args.out}")


if __name__ == "__main__":
    main()
