"""The goal-environment contract, on top of brax's ``Env``/``State``.

Every environment of gpim_jax is a brax ``Env`` (``reset``, ``step``, ``observation_size``,
``action_size``) so that it vmaps and scans like brax's own. On top of that it declares:

* ``goal_view(state)``: what the discriminator sees and where distance is measured
  (the agent's position here, a torso x or a gripper xyz elsewhere);
* ``render_goal(view, mode)``: the perceptual goal rendered from a view, pure and jit-able;
* ``goal_spec(mode)``: shape, dtype and (for vector goals) bounds of that goal;
* ``sample_goal_views(key, n)``: views drawn from the whole goal space, for evaluation;
* ``distance_scale``: the normaliser of the distance metric;
* ``view_low`` / ``view_high``: the box the views live in;
* ``episode_length``: the path length T.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

__all__ = ["Env", "State", "GoalEnv", "GoalSpec", "fix_dtypes"]


@dataclasses.dataclass(frozen=True)
class GoalSpec:
    """What π_θ receives as its goal for one render mode."""

    shape: tuple
    dtype: str = "float32"
    kind: str = "vector"  # "vector" | "image"
    low: Optional[tuple] = None  # bounds of vector goals, used to rescale them to [-1, 1]
    high: Optional[tuple] = None


def fix_dtypes(tree):
    """Cast every leaf to a fixed, strong dtype (float32 / int32 / bool).

    ``reset`` often builds weak-typed arrays while ``step`` returns strong ones; a scanned
    rollout whose carry changes type retraces. Casting the reset state keeps one trace.
    """

    def cast(x):
        x = jnp.asarray(x)
        if jnp.issubdtype(x.dtype, jnp.floating):
            return x.astype(jnp.float32)
        if jnp.issubdtype(x.dtype, jnp.bool_):
            return x.astype(jnp.bool_)
        if jnp.issubdtype(x.dtype, jnp.integer):
            return x.astype(jnp.int32)
        return x

    return jax.tree_util.tree_map(cast, tree)


class GoalEnv(Env):
    """Base class of gpim_jax environments (see the module docstring for the contract)."""

    name: str = "goal_env"
    episode_length: int = 1
    distance_scale: float = 1.0
    view_low: Sequence[float] = ()
    view_high: Sequence[float] = ()
    render_modes: tuple = ("state",)
    default_render: str = "state"

    # -- the goal contract ----------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        raise NotImplementedError

    def render_goal(self, view: jax.Array, mode: str) -> jax.Array:
        raise NotImplementedError

    def goal_spec(self, mode: str) -> GoalSpec:
        raise NotImplementedError

    def sample_goal_views(self, key: jax.Array, n: int) -> jax.Array:
        low = jnp.asarray(self.view_low, jnp.float32)
        high = jnp.asarray(self.view_high, jnp.float32)
        return jax.random.uniform(key, (n, self.view_size), minval=low, maxval=high)

    @property
    def view_size(self) -> int:
        return len(self.view_low)

    @property
    def backend(self) -> str:
        return "jax"

    def check_render_mode(self, mode: str) -> None:
        if mode not in self.render_modes:
            raise ValueError(
                f"env {self.name!r} has no goal render {mode!r}; choose one of {self.render_modes}"
            )

    def validate_goal_views(self, views: np.ndarray, trajectory: bool) -> None:
        """Raise a one-line ValueError unless ``views`` are goal views of this env.

        Final-state goals are ``[N, d]``; trajectory goals are ``[N, T, d]`` with T the path length.
        """
        views = np.asarray(views)
        d = self.view_size
        if trajectory:
            want = f"[N, {self.episode_length}, {d}]"
            ok = views.ndim == 3 and views.shape[1] == self.episode_length and views.shape[2] == d
        else:
            want = f"[N, {d}]"
            ok = views.ndim == 2 and views.shape[1] == d
        if not ok or views.shape[0] == 0:
            raise ValueError(
                f"goals for {self.name!r} must have shape {want} (goal states), got {list(views.shape)}"
            )
        if not np.all(np.isfinite(views)):
            raise ValueError("goals contain NaN or inf")
        low, high = np.asarray(self.view_low), np.asarray(self.view_high)
        if np.any(views < low - 1e-6) or np.any(views > high + 1e-6):
            raise ValueError(
                f"goals lie outside the goal space of {self.name!r}: low {low.tolist()}, high {high.tolist()}"
            )
