"""σ for the ``l2_state`` baseline: the mean squared distance ‖s − s'‖² between the observations
of two independent uniform-random-action rollouts at the same step (64 pairs of envs, T steps), so that
its reward −‖s̃' − s'_g‖² / σ is about −1 for a state unrelated to the goal's.

    python -m experiments.l2_sigma --env halfcheetah
"""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np

from envs import make_env


def mean_sq_distance(env, n: int = 64, seed: int = 0) -> dict:
    def run(key):
        k0, k1 = jax.random.split(key)
        s = jax.vmap(env.reset)(jax.random.split(k0, 2 * n))

        def body(s, k):
            a = jax.random.uniform(k, (2 * n, env.action_size), minval=-1.0, maxval=1.0)
            s = jax.vmap(env.step)(s, a)
            return s, s.obs

        return jax.lax.scan(body, s, jax.random.split(k1, env.episode_length))[1]

    obs = np.asarray(jax.jit(run)(jax.random.PRNGKey(seed)))  # [T, 2n, o]
    d2 = ((obs[:, :n] - obs[:, n:]) ** 2).sum(-1)
    return {"env": env.name, "observation_size": int(obs.shape[-1]), "mean_sq_distance": float(d2.mean()),
            "median_sq_distance": float(np.median(d2)), "per_dim_var": obs.reshape(-1, obs.shape[-1]).var(0).round(3).tolist()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="halfcheetah")
    args = ap.parse_args(argv)
    print(json.dumps(mean_sq_distance(make_env(args.env))))


if __name__ == "__main__":
    main()
