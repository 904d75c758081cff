"""Scanned rollouts of a policy over a batch of vmapped environments."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from envs.base import GoalEnv, State


@struct.dataclass
class Trajectory:
    obs: jax.Array  # [T, B, obs_size]   s_t
    action: jax.Array  # [T, B, A]
    next_obs: jax.Array  # [T, B, obs_size] s_{t+1}
    next_view: jax.Array  # [T, B, d]      goal_view(s_{t+1})
    done: jax.Array  # [T, B]


def reset_batch(env: GoalEnv, key: jax.Array, n: int) -> State:
    return jax.vmap(env.reset)(jax.random.split(key, n))


def rollout(env: GoalEnv, state: State, policy: Callable, key: jax.Array, length: int):
    """Roll ``policy(obs [B, o], t, key) -> action [B, A]`` for ``length`` steps.

    Returns ``(final_state, Trajectory)`` with time-major ``[T, B, ...]`` leaves.
    """
    step_env = jax.vmap(env.step)
    view = jax.vmap(env.goal_view)

    def step(env_state, xs):
        t, k = xs
        action = policy(env_state.obs, t, k)
        next_state = step_env(env_state, action)
        out = Trajectory(
            obs=env_state.obs,
            action=action,
            next_obs=next_state.obs,
            next_view=view(next_state),
            done=next_state.done,
        )
        return next_state, out

    keys = jax.random.split(key, length)
    return jax.lax.scan(step, state, (jnp.arange(length, dtype=jnp.int32), keys))


def flatten_time(x: jax.Array) -> jax.Array:
    """``[T, B, ...] -> [T*B, ...]``."""
    return x.reshape((-1,) + x.shape[2:])
