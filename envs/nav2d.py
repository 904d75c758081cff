"""2D navigation: a point agent in the continuous square [0, 10]².

State = agent position; action = displacement in [-1, 1]²; start at (5, 5) plus small uniform
noise; walls clip the position; path length 20 (paper, Table 2). The goal is a 50×50×3 image of
the position (a Gaussian blob on a plain background) or, for debugging, the position itself.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

IMAGE_SIZE = 50


def blob_image(
    pos: jax.Array,
    size: float,
    image_size: int = IMAGE_SIZE,
    sigma_px: float = 2.5,
    colour=(0.9, 0.15, 0.15),
    background=(1.0, 1.0, 1.0),
) -> jax.Array:
    """A ``[H, W, 3]`` float32 image in [0, 1] with a Gaussian blob at ``pos`` (x right, y up).

    Separable: the blob is the outer product of two 1-D Gaussians, so rendering costs O(H + W)
    exponentials plus one outer product.
    """
    pos = jnp.asarray(pos, jnp.float32)
    centres = (jnp.arange(image_size, dtype=jnp.float32) + 0.5) * (size / image_size)
    sigma = sigma_px * size / image_size
    gx = jnp.exp(-0.5 * ((centres - pos[0]) / sigma) ** 2)  # columns: x grows to the right
    gy = jnp.exp(-0.5 * ((centres[::-1] - pos[1]) / sigma) ** 2)  # rows: y grows upwards
    blob = gy[:, None] * gx[None, :]
    colour = jnp.asarray(colour, jnp.float32)
    background = jnp.asarray(background, jnp.float32)
    return background + blob[..., None] * (colour - background)


def pixel_of(pos, size: float, image_size: int = IMAGE_SIZE):
    """(row, col) of the pixel that contains ``pos`` in :func:`blob_image`."""
    col = jnp.clip(jnp.floor(pos[0] / size * image_size), 0, image_size - 1)
    row = jnp.clip(jnp.floor((size - pos[1]) / size * image_size), 0, image_size - 1)
    return row.astype(jnp.int32), col.astype(jnp.int32)


class Nav2D(GoalEnv):
    name = "nav2d"
    render_modes = ("image", "state")
    default_render = "image"

    def __init__(self, size: float = 10.0, episode_length: int = 20, start_noise: float = 0.1):
        self.size = float(size)
        self.episode_length = int(episode_length)
        self.start_noise = float(start_noise)
        self.distance_scale = self.size
        self.view_low = (0.0, 0.0)
        self.view_high = (self.size, self.size)

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 2

    @property
    def action_size(self) -> int:
        return 2

    def _obs(self, pos):
        return pos / (0.5 * self.size) - 1.0  # networks see the position in [-1, 1]

    def reset(self, rng: jax.Array) -> State:
        centre = jnp.full((2,), 0.5 * self.size)
        pos = centre + jax.random.uniform(rng, (2,), minval=-1.0, maxval=1.0) * self.start_noise
        state = State(
            pipeline_state=pos,
            obs=self._obs(pos),
            reward=jnp.zeros(()),
            done=jnp.zeros(()),
            metrics={},
            info={},
        )
        return fix_dtypes(state)

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        pos = jnp.clip(state.pipeline_state + action, 0.0, self.size)
        return state.replace(pipeline_state=pos, obs=self._obs(pos))

    # -- goal contract --------------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        return state.pipeline_state

    def render_goal(self, view: jax.Array, mode: str = "image") -> jax.Array:
        if mode == "image":
            return blob_image(view, self.size)
        if mode == "state":
            return jnp.asarray(view, jnp.float32)
        raise ValueError(f"nav2d has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "image":
            return GoalSpec(shape=(IMAGE_SIZE, IMAGE_SIZE, 3), kind="image")
        return GoalSpec(shape=(2,), kind="vector", low=self.view_low, high=self.view_high)
