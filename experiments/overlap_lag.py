"""Is it the joint rollout or the one-step goal lag that makes ``overlap_rollouts`` learn worse?

    python -m experiments.overlap_lag [--steps 10] [--seed 0]

Trains the nav2d preset (state goals) for ``--steps`` train steps three ways and prints the mean
Δr (π_θ's normalised final distance to its goals) over those steps: ``sequential`` (Algorithm 1
as written), ``overlap`` (``overlap_rollouts``: π_θ follows the previous step's goals, rolled
beside π_μ in one env scan) and ``lagged`` (the same one-step lag, but two separate rollouts).
"""

from __future__ import annotations

import argparse
import json

import jax

from envs import make_env
from gpim_jax.config import preset, with_overrides
from gpim_jax.train_step import GPIM


class LaggedGPIM(GPIM):
    """``overlap_rollouts`` semantics (one-step goal lag) with Step I and Step II rolled apart."""

    def rollout_both(self, mu_params, skill, theta_params, goal_views, key):
        k_mu, k_theta = jax.random.split(key)
        return self.rollout_mu(mu_params, skill, k_mu), self.rollout_theta(theta_params, goal_views, k_theta)


def mean_delta_r(cls, overlap: bool, steps: int, seed: int) -> float:
    cfg = with_overrides(preset("nav2d"), {"overlap_rollouts": overlap, "goal_render": "state", "seed": seed})
    gpim = cls(cfg, make_env("nav2d"))
    state = jax.jit(gpim.init)(jax.random.PRNGKey(seed))
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: gpim.train_step(c), s, None, length=steps))
    _, metrics = run(state)
    return float(metrics["delta_r"].mean())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    out = {name: round(mean_delta_r(cls, ov, a.steps, a.seed), 3) for name, cls, ov in
           (("sequential", GPIM, False), ("overlap", GPIM, True), ("lagged", LaggedGPIM, True))}
    print(json.dumps({"steps": a.steps, "seed": a.seed, "mean_delta_r": out}))


if __name__ == "__main__":
    main()
