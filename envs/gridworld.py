"""Discrete gridworlds: a 7×7 x-y grid (``grid7``) and a four-room world (``fourrooms``).

Both take one of 5 actions — 0 stay, 1 up (+y), 2 down (−y), 3 left (−x), 4 right (+x) — handed
to ``step`` as a one-hot vector (the policy's output; :meth:`GoalEnv.action_from_policy` takes its
argmax). A move into a wall or off the grid leaves the agent where it is. The agent's cell is
stored as float32 ``(x, y)`` in ``pipeline_state``; the observation is that cell scaled to
[-1, 1]; the goal view (what q_φ sees and where distance is measured) is the cell itself.

``fourrooms`` (paper, Appendix A.4, Figs. 14/15), 11×11 cells, x right and y up::

    y=10  B B B B B # M M M M M
          B B B B B # M M M M M        B blue    (code 10)    # wall
          B B B B B # M M M M M        G green   (code 00)    + hub
          B B B B B # M M M M M        O orange  (code 01)    S start (hub centre)
    y= 6  B B B B B + M M M M M        M magenta (code 11)
    y= 5  # # # # + S + # # # #
    y= 4  G G G G G + O O O O O
          G G G G G # O O O O O
          G G G G G # O O O O O
          G G G G G # O O O O O
    y= 0  G G G G G # O O O O O
          x=0     x=4 x=6    x=10

A cross of walls on x = 5 and y = 5 splits the grid into four 5×5 rooms. The hub is the plus of
5 open cells around the centre (5, 5); each of its 4 arms is a doorway into the two rooms beside
it, so every room is 2 steps from the centre by either of two ways (magenta: up-right or
right-up). The agent starts in the hub's centre (5, 5) (``start="hub"``: on a uniform hub cell).

Layout choices (from GPIM runs of other layouts, see experiments/results/fourrooms/README.md):
with one start cell whose four neighbours are open, π_μ's 4 skills settle one per room. Starting
anywhere in the plus let some skills rest on a doorway that only they used (q_φ then pays π_θ as
much there as in the room); a 3-cell hub column (only up / down out of the centre) made "stay
in the hub" a skill of its own; starts uniform over the grid gave direction skills, not rooms.

The room code is the quadrant: bit 0 = "upper half" (y > 5), bit 1 = "right half" (x > 5), so
blue = 10 (upper left), green = 00 (lower left), orange = 01 (lower right), magenta = 11 (upper
right). **Hub cells** follow the same rule with the centre lines counted to the lower / left
side: (5, 5), (4, 5), (5, 4) render 00 (like green), (6, 5) renders 01 (like orange), (5, 6)
renders 10 (like blue). Hence a cell renders to 11 exactly when it lies in the magenta room:
holding out the magenta room holds out the code 11 completely. Hub cells lie in no room: an
episode that ends there is no success.
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes
from envs.nav2d import IMAGE_SIZE, blob_image

# (dx, dy) of the actions: stay, up, down, left, right
MOVES = np.array([[0, 0], [0, 1], [0, -1], [-1, 0], [1, 0]], np.float32)
ACTION_NAMES = ("stay", "up", "down", "left", "right")


class _Grid(GoalEnv):
    """A grid of ``width × height`` cells with a static wall mask ``walls[x, y]``."""

    discrete_actions = True
    width: int = 7
    height: int = 7

    def _setup(self, walls: np.ndarray, episode_length: int) -> None:
        self.walls = np.asarray(walls, bool)  # [width, height], indexed [x, y]
        self.episode_length = int(episode_length)
        self.view_low = (0.0, 0.0)
        self.view_high = (float(self.width - 1), float(self.height - 1))

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 2

    @property
    def action_size(self) -> int:
        return len(MOVES)

    def _obs(self, pos):
        high = jnp.asarray(self.view_high, jnp.float32)
        return 2.0 * pos / high - 1.0

    def _state(self, pos) -> State:
        return fix_dtypes(
            State(pipeline_state=pos, obs=self._obs(pos), reward=jnp.zeros(()), done=jnp.zeros(()),
                  metrics={}, info={})
        )

    def start_cells(self) -> np.ndarray:
        raise NotImplementedError

    def reset(self, rng: jax.Array) -> State:
        starts = jnp.asarray(self.start_cells(), jnp.float32)
        pos = starts[jax.random.randint(rng, (), 0, starts.shape[0])]
        return self._state(pos)

    def blocked(self, pos) -> jax.Array:
        """Whether the cells ``pos [..., 2]`` lie off the grid or in a wall."""
        x = pos[..., 0].astype(jnp.int32)
        y = pos[..., 1].astype(jnp.int32)
        inside = (x >= 0) & (x < self.width) & (y >= 0) & (y < self.height)
        wall = jnp.asarray(self.walls)[jnp.clip(x, 0, self.width - 1), jnp.clip(y, 0, self.height - 1)]
        return ~inside | wall

    def step(self, state: State, action: jax.Array) -> State:
        index = self.action_from_policy(action)
        pos = state.pipeline_state
        proposed = pos + jnp.asarray(MOVES)[index]
        pos = jnp.where(self.blocked(proposed), pos, proposed)
        return state.replace(pipeline_state=pos, obs=self._obs(pos))

    # -- goal contract --------------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        return state.pipeline_state

    def open_cells(self) -> np.ndarray:
        """``[n, 2]`` float32 (x, y) of every cell that is not a wall."""
        xs, ys = np.nonzero(~self.walls)
        return np.stack([xs, ys], -1).astype(np.float32)

    def sample_goal_views(self, key: jax.Array, n: int) -> jax.Array:
        cells = jnp.asarray(self.open_cells())
        return cells[jax.random.randint(key, (n,), 0, cells.shape[0])]


class GridNav(_Grid):
    """7×7 open grid, x-y goals (paper, Appendix B.2, discrete state space). Start: the middle
    cell (3, 3); path length 10; distance scale 6 (the largest coordinate difference, in cells)."""

    name = "grid7"
    render_modes = ("state", "image")
    default_render = "state"
    # CPU default: `python -m gpim_jax train --env grid7` ran 160k env steps in 44 s here and ended
    # at eval distance 0.047 (uniform goal cells, deterministic π_θ; 1 cell = 0.167)
    preset = {
        "num_skills": 16,
        "num_envs": 16,
        "updates_per_step": 16,
        "buffer_size": 20_000,
        "total_env_steps": 160_000,
        "eval_every": 10,
        "checkpoint_every": 50,
        "sac": {"hidden": 64, "batch_size": 128, "alpha": 0.1, "discount": 0.95},
        "disc": {"hidden": 64},
    }

    def __init__(self, size: int = 7, episode_length: int = 10):
        self.width = self.height = int(size)
        self._setup(np.zeros((self.width, self.height), bool), episode_length)
        self.distance_scale = float(self.width - 1)

    def start_cells(self) -> np.ndarray:
        return np.array([[self.width // 2, self.height // 2]], np.float32)

    def render_goal(self, view: jax.Array, mode: str = "state") -> jax.Array:
        if mode == "state":
            return jnp.asarray(view, jnp.float32)
        if mode == "image":  # a blob at the cell's centre, on a [0, size]² canvas
            return blob_image(jnp.asarray(view, jnp.float32) + 0.5, float(self.width))
        raise ValueError(f"grid7 has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "image":
            return GoalSpec(shape=(IMAGE_SIZE, IMAGE_SIZE, 3), kind="image")
        return GoalSpec(shape=(2,), kind="vector", low=self.view_low, high=self.view_high)


ROOMS = ("blue", "green", "orange", "magenta")
ROOM_CODES = {"blue": (1.0, 0.0), "green": (0.0, 0.0), "orange": (0.0, 1.0), "magenta": (1.0, 1.0)}
# RGB of the rooms, for pictures
ROOM_COLOURS = {"blue": (0.2, 0.35, 0.9), "green": (0.2, 0.7, 0.3), "orange": (1.0, 0.6, 0.1),
                "magenta": (0.85, 0.2, 0.8)}


class FourRooms(_Grid):
    """Four 5×5 rooms around a plus-shaped hub (see the module docstring). Goals are the 2-bit
    room codes; success = the final cell lies in the goal's room; goal set ``magenta``."""

    name = "fourrooms"
    render_modes = ("code", "state")
    default_render = "code"
    goal_sets = ("magenta",)
    has_success = True
    width = height = 11
    centre = 5
    # CPU default, about 3 minutes on a 2-core CPU (experiments/fourrooms.py). K = 8 skills (two
    # per room) rather than 4: with 4, each skill came to own one doorway arm and π_θ's route to
    # each trained room took a different first move, so magenta's (held out) had none to borrow;
    # α = 1 keeps π_μ exploring until its skills fill the rooms; one hidden layer.
    preset = {
        "num_skills": 8,
        "num_envs": 16,
        "updates_per_step": 32,
        "buffer_size": 10_000,
        "total_env_steps": 200_000,
        "steps_per_call": 5,
        "eval_every": 25,
        "checkpoint_every": 100,
        "num_eval_goals": 40,
        # goal_linear: π_θ's outputs affine in the code, so the held-out 11 gets 10 + 01 − 00
        # (experiments/results/fourrooms/README.md: sampled-action magenta 0.39 -> 0.64 over 5 seeds)
        "sac": {"hidden": 64, "layers": 1, "batch_size": 128, "alpha": 1.0, "discount": 0.9, "lr": 3e-4,
                "goal_linear": True},
        "disc": {"hidden": 64},
    }

    def __init__(self, episode_length: int = 10, start: str = "centre"):
        if start not in ("centre", "hub"):
            raise ValueError(f"fourrooms start must be 'centre' or 'hub', got {start!r}")
        self.start = start
        c = self.centre
        walls = np.zeros((self.width, self.height), bool)
        walls[c, :] = True
        walls[:, c] = True
        for x, y in self.hub_cells().astype(int):
            walls[x, y] = False
        self._setup(walls, episode_length)
        self.distance_scale = float(self.width - 1)

    def hub_cells(self) -> np.ndarray:
        c = self.centre
        return np.array([[c, c], [c, c + 1], [c, c - 1], [c - 1, c], [c + 1, c]], np.float32)

    def start_cells(self) -> np.ndarray:
        if self.start == "hub":
            return self.hub_cells()
        return np.array([[self.centre, self.centre]], np.float32)

    # -- rooms ----------------------------------------------------------------------------
    def code_of(self, view: jax.Array) -> jax.Array:
        """``[..., 2] -> [..., 2]`` float32 room code (upper, right) of a cell."""
        view = jnp.asarray(view, jnp.float32)
        upper = view[..., 1] > self.centre
        right = view[..., 0] > self.centre
        return jnp.stack([upper, right], -1).astype(jnp.float32)

    def room_of(self, view: jax.Array) -> jax.Array:
        """``[..., 2] -> int32 [...]``: index into :data:`ROOMS` of the room a cell lies in, −1 for
        hub (and wall) cells."""
        view = jnp.asarray(view, jnp.float32)
        c = self.centre
        in_room = (view[..., 0] != c) & (view[..., 1] != c)
        upper, right = view[..., 1] > c, view[..., 0] > c
        # blue 0 (upper left), green 1 (lower left), orange 2 (lower right), magenta 3 (upper right)
        idx = jnp.where(upper, jnp.where(right, 3, 0), jnp.where(right, 2, 1))
        return jnp.where(in_room, idx, -1).astype(jnp.int32)

    def room_cells(self, room: str) -> np.ndarray:
        """``[25, 2]`` float32 cells of the named room."""
        upper, right = {"blue": (True, False), "green": (False, False), "orange": (False, True),
                        "magenta": (True, True)}[room]
        c = self.centre
        xs = np.arange(c + 1, self.width) if right else np.arange(0, c)
        ys = np.arange(c + 1, self.height) if upper else np.arange(0, c)
        return np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2).astype(np.float32)

    # -- goal contract --------------------------------------------------------------------
    def render_goal(self, view: jax.Array, mode: str = "code") -> jax.Array:
        if mode == "code":
            return self.code_of(view)
        if mode == "state":
            return jnp.asarray(view, jnp.float32)
        raise ValueError(f"fourrooms has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "code":
            return GoalSpec(shape=(2,), kind="vector", low=(0.0, 0.0), high=(1.0, 1.0))
        return GoalSpec(shape=(2,), kind="vector", low=self.view_low, high=self.view_high)

    def success(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        goal_room = self.room_of(goal_view)
        return (self.room_of(achieved_view) == goal_room) & (goal_room >= 0)

    def in_goal_set(self, views: jax.Array, name: str) -> jax.Array:
        self.check_goal_set(name)
        return self.room_of(views) == ROOMS.index(name)

    def sample_goal_views(self, key: jax.Array, n: int) -> jax.Array:
        """Uniform over the 100 room cells (hub cells are no goals)."""
        cells = jnp.asarray(np.concatenate([self.room_cells(r) for r in ROOMS]))
        return cells[jax.random.randint(key, (n,), 0, cells.shape[0])]

    def eval_tasks(self, key: jax.Array, n: int, goal_set: Optional[str] = None):
        """Episodes from the hub centre (whatever ``start`` training uses) to goals in the rooms:
        goal i lies in room ``ROOMS[i % 4]`` (a uniform cell of it), or in the magenta room for
        ``goal_set="magenta"``."""
        if goal_set is not None:
            self.check_goal_set(goal_set)
        s0 = jax.vmap(self._state)(jnp.full((n, 2), float(self.centre), jnp.float32))
        cells = jnp.asarray(np.stack([self.room_cells(r) for r in ROOMS]))  # [4, 25, 2]
        if goal_set is None:
            room = jnp.arange(n) % len(ROOMS)
        else:
            room = jnp.full((n,), ROOMS.index(goal_set))
        pick = jax.random.randint(key, (n,), 0, cells.shape[1])
        return s0, cells[room, pick]
