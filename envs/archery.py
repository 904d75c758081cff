"""Archery (paper, §5 and Fig. 4): choose an angle, shoot one arrow, it lands on a line.

The archer stands at distance ``D`` in front of the centre of a target line ``[-L/2, L/2]``
(default L = 10, D = 5). One action ``a ∈ [-1, 1]`` sets the shooting angle
``θ = a · θ_max`` with ``θ_max = atan(L / 2D)`` (45° by default), and the arrow lands at
``x = D · tan θ`` — so ``a = ±1`` reaches the line's ends and ``a = 0`` its centre. One step per
episode (path length T = 1); the episode ends there (``done = 1``: nothing to bootstrap).

``stochastic=True`` is the paper's stochastic archery: with probability 0.5 the angle is mirrored
(``θ → −θ``), so the arrow lands at the mirror image ``−x``. The coin comes from a PRNG key kept
in ``state.info["rng"]`` (split at every step), so ``step`` stays pure and jit-able;
``state.info["mirrored"]`` records whether the last shot was mirrored.

Goal view: the landing position (1 float). Renders: ``"state"`` (the position as a 1-vector, the
default) and ``"image"`` (a 10×50×3 strip with a Gaussian blob at the landing column).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

IMAGE_HEIGHT, IMAGE_WIDTH = 10, 50


def strip_image(
    x: jax.Array,
    low: float,
    high: float,
    height: int = IMAGE_HEIGHT,
    width: int = IMAGE_WIDTH,
    sigma_px: float = 1.5,
    colour=(0.9, 0.15, 0.15),
    background=(1.0, 1.0, 1.0),
) -> jax.Array:
    """A ``[height, width, 3]`` float32 image in [0, 1]: the line as a strip, with a Gaussian
    band at the column of ``x`` (x grows to the right)."""
    x = jnp.asarray(x, jnp.float32).reshape(())
    size = high - low
    centres = low + (jnp.arange(width, dtype=jnp.float32) + 0.5) * (size / width)
    sigma = sigma_px * size / width
    g = jnp.exp(-0.5 * ((centres - x) / sigma) ** 2)  # [W]
    blob = jnp.broadcast_to(g[None, :], (height, width))
    colour = jnp.asarray(colour, jnp.float32)
    background = jnp.asarray(background, jnp.float32)
    return background + blob[..., None] * (colour - background)


class Archery(GoalEnv):
    name = "archery"
    episode_length = 1
    render_modes = ("state", "image")
    default_render = "state"
    has_success = True
    # CPU default (~1.5 min on 2 cores): 16 skills spread over the line, 64 arrows per policy
    # per train step, 16 SAC / q_φ updates per train step, 80k env steps (625 train steps).
    preset = {
        "num_skills": 16,
        "num_envs": 64,
        "updates_per_step": 16,
        "buffer_size": 20_000,
        "total_env_steps": 80_000,
        "steps_per_call": 25,
        "eval_every": 125,
        "checkpoint_every": 625,
        # α = 0.05, not 0.2: in the stochastic variant E[r | a] = E[r | −a], so every skill's
        # mean action sits on a saddle at a = 0; with α = 0.2 π_μ's skills stayed symmetric
        # (differing only in width, q_φ accuracy 0.23 after 240k steps), with α = 0.05 they spread.
        "sac": {"hidden": 64, "batch_size": 128, "alpha": 0.05},
        "disc": {"hidden": 64},
    }

    def __init__(
        self,
        stochastic: bool = False,
        length: float = 10.0,
        distance: float = 5.0,
        mirror_prob: float = 0.5,
        success_radius: float = 0.5,
    ):
        self.stochastic = bool(stochastic)
        self.length = float(length)
        self.distance = float(distance)
        self.mirror_prob = float(mirror_prob)
        self.success_radius = float(success_radius)
        self.half = 0.5 * self.length
        self.max_angle = math.atan(self.half / self.distance)
        self.distance_scale = self.length
        self.view_low = (-self.half,)
        self.view_high = (self.half,)
        if self.stochastic:
            self.name = "archery_stochastic"

    # -- geometry -------------------------------------------------------------------------
    def angle(self, action: jax.Array) -> jax.Array:
        """The shooting angle (radians, 0 = straight at the line's centre) of an action."""
        a = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        return a * self.max_angle

    def landing(self, action: jax.Array, mirrored=False) -> jax.Array:
        """Where the arrow shot with ``action`` (``[..., 1]``) lands: ``[..., 1]``; a mirrored
        shot flies at −θ and lands at the mirror image."""
        theta = self.angle(action)
        theta = jnp.where(jnp.asarray(mirrored, jnp.bool_)[..., None], -theta, theta)
        return jnp.clip(self.distance * jnp.tan(theta), -self.half, self.half)

    def action_for(self, x: jax.Array) -> jax.Array:
        """The action whose (unmirrored) arrow lands at ``x``: the inverse of :meth:`landing`."""
        x = jnp.clip(jnp.asarray(x, jnp.float32), -self.half, self.half)
        return jnp.arctan(x / self.distance) / self.max_angle

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 1

    @property
    def action_size(self) -> int:
        return 1

    def _obs(self, x):
        return x / self.half  # the landing position in [-1, 1] (0 before the shot)

    def reset(self, rng: jax.Array) -> State:
        x = jnp.zeros((1,))
        state = fix_dtypes(
            State(
                pipeline_state=x,
                obs=self._obs(x),
                reward=jnp.zeros(()),
                done=jnp.zeros(()),
                metrics={},
                info={"mirrored": jnp.zeros((), jnp.bool_)},
            )
        )
        # the key goes in after fix_dtypes, which would cast its uint32 data to int32
        info = dict(state.info, rng=jax.random.fold_in(rng, 1))
        return state.replace(info=info)

    def step(self, state: State, action: jax.Array) -> State:
        rng, k_flip = jax.random.split(state.info["rng"])
        if self.stochastic:
            mirrored = jax.random.bernoulli(k_flip, self.mirror_prob)
        else:
            mirrored = jnp.zeros((), jnp.bool_)
        x = self.landing(action, mirrored)
        return state.replace(
            pipeline_state=x,
            obs=self._obs(x),
            done=jnp.ones(()),
            info={**state.info, "rng": rng, "mirrored": mirrored},
        )

    # -- goal contract --------------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        return state.pipeline_state

    def render_goal(self, view: jax.Array, mode: str = "state") -> jax.Array:
        if mode == "state":
            return jnp.asarray(view, jnp.float32).reshape((1,))
        if mode == "image":
            return strip_image(view, -self.half, self.half)
        raise ValueError(f"{self.name} has no goal render {mode!r}; choose one of {self.render_modes}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "image":
            return GoalSpec(shape=(IMAGE_HEIGHT, IMAGE_WIDTH, 3), kind="image")
        return GoalSpec(shape=(1,), kind="vector", low=self.view_low, high=self.view_high)

    def success(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        """The arrow hit the target: it landed within ``success_radius`` of it."""
        return jnp.abs(achieved_view[..., 0] - goal_view[..., 0]) <= self.success_radius


class ArcheryStochastic(Archery):
    """``Archery(stochastic=True)`` under its own class, for a registry entry such as
    ``"archery_stochastic": "envs.archery:ArcheryStochastic"`` (``make_env`` passes no flags)."""

    name = "archery_stochastic"

    def __init__(self, stochastic: bool = True, **kwargs):
        super().__init__(stochastic=stochastic, **kwargs)
