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

Optional parts, with defaults that fit position goals:

* ``discrete_actions``: True when the env takes one of ``action_size`` actions; the policy then
  hands ``step`` a one-hot vector and the trainer uses discrete SAC;
* ``disc_features(view)`` / ``disc_feature_bounds``: what q_φ sees of a view (default: the view
  itself, within ``view_low`` / ``view_high``), for envs whose view holds more than the skills
  should be told apart by;
* ``goal_distance(achieved_view, goal_view)``: normalised distance (default L2 / ``distance_scale``);
* ``success(achieved_view, goal_view)``: whether a goal counts as reached (default: none defined);
* ``goal_sets`` / ``in_goal_set(views, name)``: named subsets of the goal space (e.g. a held-out
  colour-shape combination) that training can leave out and evaluation can target;
* ``eval_tasks(key, n, goal_set)``: initial states and goal views for evaluation (default: fresh
  resets and ``sample_goal_views``).
* ``object_slots`` / ``goal_object_mask(render_mode)``: where the observation lists objects
  (``(start, count, offset_dim, feature_dim)``: ``count`` objects from ``start`` on, each its
  offset from the agent then its features), and which goal features may match which object
  features, for ``sac.object_attention`` (default: no slots; every pair may match).
* ``goal_table_views()`` / ``goal_index(view)``: for goals from a finite set, one view per goal
  and the row a view renders as, for ``encoder.goal_table`` (default: None, no table).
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
    """Cast every leaf to a fixed, strong dtype (float32 / int32 / uint32 / bool).

    ``reset`` often builds weak-typed arrays while ``step`` returns strong ones; a scanned
    rollout whose carry changes type retraces. Casting the reset state keeps one trace.
    """

    def cast(x):
        x = jnp.asarray(x)
        if jnp.issubdtype(x.dtype, jnp.floating):
            return x.astype(jnp.float32)
        if jnp.issubdtype(x.dtype, jnp.bool_):
            return x.astype(jnp.bool_)
        if jnp.issubdtype(x.dtype, jnp.unsignedinteger):
            return x.astype(jnp.uint32)  # e.g. raw PRNG keys, which must stay uint32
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
    discrete_actions: bool = False
    goal_sets: tuple = ()  # names accepted by in_goal_set / eval_tasks
    has_success: bool = False  # True where success() is defined
    preset: dict = {}  # overrides of GPIMConfig for this env's CPU default (nested dicts for sac, ...)
    # (start, count, offset_dim, feature_dim) of the objects in the observation, for
    # sac.object_attention; None: the env lists no objects
    object_slots: Optional[tuple] = None
    # (start, stop): observation entries indexed by object identity (not by slot), which
    # sac.attention_hide_identity keeps out of the object-attention networks' state MLP; None: none
    identity_slots: Optional[tuple] = None

    # -- the goal contract ----------------------------------------------------------------
    def goal_object_mask(self, render_mode: str) -> Optional[tuple]:
        """``[G][F]`` 0/1 tuples: which features of a ``render_mode`` goal (as the identity
        encoder gives them) may interact with which object features of ``object_slots`` in
        sac.object_attention. None: all of them."""
        del render_mode
        return None

    def goal_factor_mask(self, render_mode: str) -> Optional[tuple]:
        """``[2][F]`` 0/1 tuples for ``encoder.factorised``: which object features of
        ``object_slots`` the colour half (row 0) and the shape half (row 1) of z may score. None:
        the env names no such factors."""
        del render_mode
        return None

    def goal_table_views(self) -> Optional[jax.Array]:
        """For envs whose goals come from a finite set (``encoder.goal_table``): ``[G, d]`` views
        that render to each of the G goals, with :meth:`goal_index` naming the one a view renders
        to, so that ``render_goal(v) == render_goal(goal_table_views()[goal_index(v)])`` for every
        view and render mode. None: the goals are not a finite set."""
        return None

    def goal_index(self, view: jax.Array) -> jax.Array:
        """``[..., d]`` views -> ``[...]`` int32: the row of :meth:`goal_table_views` each renders as."""
        raise NotImplementedError(f"env {self.name!r} has no finite goal table")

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

    def disc_features(self, view: jax.Array) -> jax.Array:
        return view

    @property
    def disc_feature_bounds(self) -> tuple:
        return tuple(self.view_low), tuple(self.view_high)

    def goal_distance(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        """Normalised distance between achieved views and goal views ``[..., d] -> [...]``."""
        return jnp.linalg.norm(achieved_view - goal_view, axis=-1) / self.distance_scale

    def success(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        raise NotImplementedError(f"env {self.name!r} defines no success criterion")

    def in_goal_set(self, views: jax.Array, name: str) -> jax.Array:
        """``[..., d] -> bool[...]``: whether each goal view lies in the named goal set."""
        self.check_goal_set(name)
        raise NotImplementedError

    def check_goal_set(self, name: str) -> None:
        if name not in self.goal_sets:
            known = ", ".join(self.goal_sets) if self.goal_sets else "none"
            raise ValueError(f"env {self.name!r} has no goal set {name!r}; known goal sets: {known}")

    def goal_valid(self, view: jax.Array) -> jax.Array:
        """Whether a state π_μ reached (its goal view ``[..., d]``) renders to a goal at all: by
        default every state does. Colour-shape goals name the object the agent ended at, so a
        π_μ episode that ended at no object gives π_θ no goal."""
        return jnp.ones(view.shape[:-1], bool)

    def reset_for_goal(self, rng: jax.Array, goal_view: jax.Array) -> State:
        """π_θ's s̃_0 for a goal rendered from ``goal_view``: by default s̃_0 ~ p_0, whatever the
        goal. Envs whose layouts are random and whose goals name an object (colour-shape) draw
        from p_0 given that the named object is in the scene, as their ``eval_tasks`` do."""
        del goal_view
        return self.reset(rng)

    @property
    def goal_free_reset(self) -> bool:
        """Whether π_θ's s̃_0 ignores the goal (``reset_for_goal`` is the default), so that it
        can be drawn before the goal exists (GPIM's lockstep rollouts)."""
        return type(self).reset_for_goal is GoalEnv.reset_for_goal

    def eval_tasks(self, key: jax.Array, n: int, goal_set: Optional[str] = None):
        """``(initial states [n], goal views [n, d])`` for evaluating π_θ. ``goal_set`` restricts
        the goals to a named set where the env defines one."""
        if goal_set is not None:
            self.check_goal_set(goal_set)
        k_reset, k_goal = jax.random.split(key)
        s0 = jax.vmap(self.reset)(jax.random.split(k_reset, n))
        return s0, self.sample_goal_views(k_goal, n)

    def action_from_policy(self, action: jax.Array) -> jax.Array:
        """Discrete envs: the index of a one-hot action vector."""
        return jnp.argmax(action, axis=-1) if self.discrete_actions else action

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
