"""Colour-shape navigation: go to the object whose colour and shape the goal names.

A point agent moves in the continuous square [0, 10]² (actions are displacements in [-1, 1]²,
path length 20, start at (5, 5) plus small noise, as in :mod:`envs.nav2d`). Each episode places
three objects with three distinct colour-shape combinations (colours red, blue × shapes circle,
square: 4 combinations, as in the paper's Fig. 5a) at fresh positions, at least 1.6 apart. One of
them is the target of the goal; the other two are distractors. π_θ's episode has its own fresh
layout (s̃_0 ~ p_0 given that the goal's object is in it, see ``reset_for_goal``).

* Reaching an object: with ``stop_at_object`` (default) the agent stops on the first object
  its move passes within ``touch_radius`` (0.5) of, and stays there for the rest of the episode —
  "the object the agent ended at" is then well defined (GoTo tasks end on reaching an object).
  ``goal_valid``: a state renders to a goal only where the agent is at an object, so π_μ's
  episodes that end at none give π_θ no goal (the train step swaps them for valid goals of the
  batch). ``reset_for_goal``: π_θ's s̃_0 ~ p_0 given that the goal's object is in the scene (a
  fresh layout, one of its three combinations replaced by the goal's if it was not drawn).
* Observation: the agent's position, per combination a present flag and its offset, and per
  object its offset from the agent and its colour and shape one-hots (32 floats).
* Goal view (where distance is measured, what the goal is rendered from): the agent's distance
  to the object of each of the 4 combinations, 15 for a combination not in the episode.
* What q_φ sees of it (``disc_features``; default mode ``touched``, below). Mode ``centred``: the present objects' distances
  relative to the scene's own mean and spread, (d − mean)/(std + 1), 0 for absent ones. This
  says which object the agent is closer to than to the others, but not where in the room it is,
  so π_μ's skills cannot differ by location. Measured: with the raw distances q_φ told skills
  apart by location ("far from everything", "centre"), and π_θ stayed at ≤ 12% success; with a
  sharp softmax (``softmax``, τ = 1) or a nearest-object one-hot (``nearest``), q_φ never left
  chance in 150k–250k steps (no gradient to start the skills); ``centred`` gave object skills.
  ``touch`` adds a one-hot of the combination the agent is at (zeros when at none): skills then
  hovered near objects without touching them (0.20 success at 640k env steps). ``touched``, that
  one-hot alone, is the default: 0.56 at 3.84M (experiments/results/colour_shape/README.md).
* Render of a state π_μ reached: the colour-shape code of the object nearest to the agent,
  as one-hot colour + one-hot shape (``code``, a text-like goal, 4 floats), or as a 50×50×3
  image of that shape in its colour on a plain background (``image``: grey; ``image_white``:
  white, the paper's generalisation test trains on grey and tests on white).
* Success: the agent ends within 1 unit of the goal's object. Distance: the agent's distance to
  it over 10.
* Goal set ``blue_circle``: goals naming the blue circle (left out of training, then tested).
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

COLOURS = ("red", "blue")
SHAPES = ("circle", "square")
RGB = ((0.85, 0.1, 0.1), (0.1, 0.2, 0.9))
BACKGROUNDS = {"grey": (0.5, 0.5, 0.5), "white": (1.0, 1.0, 1.0)}
NUM_COMBOS = len(COLOURS) * len(SHAPES)
NUM_OBJECTS = 3
ABSENT = 15.0  # the goal-view distance of a combination that is not in the episode
IMAGE_SIZE = 50


def combo_index(colour: str, shape: str) -> int:
    return COLOURS.index(colour) * len(SHAPES) + SHAPES.index(shape)


BLUE_CIRCLE = combo_index("blue", "circle")


def combo_code(combo: jax.Array) -> jax.Array:
    """Combination index -> one-hot colour (2) ++ one-hot shape (2)."""
    colour, shape = combo // len(SHAPES), combo % len(SHAPES)
    return jnp.concatenate([jax.nn.one_hot(colour, len(COLOURS)), jax.nn.one_hot(shape, len(SHAPES))])


def shape_image(combo: jax.Array, background=(0.5, 0.5, 0.5), size: int = IMAGE_SIZE) -> jax.Array:
    """A ``[size, size, 3]`` image of the combination's shape, in its colour, centred on a plain
    background. Edges are soft (a sigmoid of the signed distance), so the render is smooth."""
    colour, shape = combo // len(SHAPES), combo % len(SHAPES)
    c = (jnp.arange(size, dtype=jnp.float32) + 0.5) / size * 2.0 - 1.0  # pixel centres in [-1, 1]
    x = c[None, :]
    y = -c[:, None]
    r = 0.6
    sd_circle = jnp.sqrt(x**2 + y**2) - r
    sd_square = jnp.maximum(jnp.abs(x), jnp.abs(y)) - 0.8 * r
    sd = jnp.stack([sd_circle, sd_square])[shape]
    mask = jax.nn.sigmoid(-sd * size / 2.0)[..., None]  # ~1 px soft edge
    fg = jnp.asarray(RGB, jnp.float32)[colour]
    bg = jnp.asarray(background, jnp.float32)
    return bg + mask * (fg - bg)


class ColourShapeNav(GoalEnv):
    name = "colour_shape"
    render_modes = ("code", "image", "image_white")
    default_render = "code"
    goal_sets = ("blue_circle",)
    has_success = True
    success_radius = 1.0
    proximity_temperature = 1.0  # τ of disc_features
    DISC_MODES = ("centred", "touch", "touched", "softmax", "nearest")  # what q_φ sees (module docstring)
    # CPU preset (measured best of the configs tried, experiments/results/colour_shape/README.md):
    # q_φ reads the touched one-hot; log q floored at −5 (π_θ's critic stays bounded); α 0.05 and
    # γ 0.9 for 20-step episodes; hidden 64 / batch 128, so that 7.68M env steps fit in 20 min here
    # (790 s alone, ~890 s with two runs side by side); goal-linear networks (seeds 0/1/2: 0.74/0.44/0.40 against
    # 0.56/0.30/0.32 without; session 6). Views at no object score the floor from 1.5M env steps on
    # (disc.goalless_after): skills that settled on "nowhere" then move to objects. Seeds 0/1/2 at
    # 3.84M: 0.38/0.52/0.66 without the switch, 0.54/0.60/0.72 with it; at 7.68M with it
    # 0.68/0.64/0.70 (session 11).
    # sac.object_attention instead (session 8): 0.38, and 0.04 on held-out blue-circle goals (0.16 here).
    # Session 13: skills released one by one (goalless_stagger 1M), π_θ's reward averaged over
    # q_φ's posterior of the goal (theta_reward posterior) and a quarter of π_θ's batch from π_μ's
    # replay relabelled with its own final goal (theta_mu_share 0.25): seeds 0/1 reach 0.98/0.96 at
    # 7.68M where the same without theta_mu_share gave 0.80/0.72; success ≥ 0.9 from ~3M env steps,
    # so the preset stops at 5.12M: seeds 0/1/2/3 0.98/0.96/0.90/1.00, 794–877 s of training with
    # two runs side by side (experiments/results/colour_shape/session13/).
    preset = {
        "num_skills": NUM_COMBOS,
        "total_env_steps": 5_120_000,
        "eval_every": 40,
        "theta_reward": "posterior",
        "theta_mu_share": 0.25,
        "disc": {"log_q_floor": -5.0, "goalless_log_q": -5.0, "goalless_after": 1_500_000,
                 "goalless_stagger": 1_000_000},
        "sac": {"alpha": 0.05, "discount": 0.9, "hidden": 64, "batch_size": 128, "goal_linear": True},
    }

    # sac.object_attention: the per-object block of the observation (after the agent's position
    # and the per-combination slots), each object's offset (2) then colour and shape one-hots (4)
    object_slots = (2 + NUM_COMBOS * 3, NUM_OBJECTS, 2, len(COLOURS) + len(SHAPES))
    # sac.attention_hide_identity: the per-combination present flags and offsets
    identity_slots = (2, 2 + NUM_COMBOS * 3)

    def goal_object_mask(self, render_mode: str):
        """Code goals: goal colour dims match only object colour dims, goal shape dims only object
        shape dims (the score is a colour term plus a shape term). Image goals: no mask."""
        if render_mode != "code":
            return None
        nc = len(COLOURS)
        n = nc + len(SHAPES)
        return tuple(tuple(float((i < nc) == (j < nc)) for j in range(n)) for i in range(n))

    def goal_factor_mask(self, render_mode: str):
        """Image goals read by a factorised encoder: its colour half scores the objects' colour
        one-hots, its shape half their shape one-hots."""
        if render_mode not in ("image", "image_white"):
            return None
        nc, ns = len(COLOURS), len(SHAPES)
        return (tuple([1.0] * nc + [0.0] * ns), tuple([0.0] * nc + [1.0] * ns))

    def __init__(self, size: float = 10.0, episode_length: int = 20, start_noise: float = 0.1,
                 stop_at_object: bool = True, touch_radius: float = 0.5, disc_mode: str = "touched"):
        if disc_mode not in self.DISC_MODES:
            raise ValueError(f"colour_shape disc_mode must be one of {self.DISC_MODES}, got {disc_mode!r}")
        self.disc_mode = disc_mode
        self.stop_at_object = bool(stop_at_object)
        self.touch_radius = float(touch_radius)
        self.size = float(size)
        self.episode_length = int(episode_length)
        self.start_noise = float(start_noise)
        self.distance_scale = self.size
        self.view_low = (0.0,) * NUM_COMBOS
        self.view_high = (ABSENT,) * NUM_COMBOS

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 2 + NUM_COMBOS * 3 + NUM_OBJECTS * (2 + len(COLOURS) + len(SHAPES))

    @property
    def action_size(self) -> int:
        return 2

    def _layout(self, key):
        """Three distinct combinations and positions: distinct cells of a 4×4 grid over [1.5, 8.5]²,
        jittered by up to 0.35, so objects are at least 1.63 apart."""
        k_combo, k_cell, k_jit = jax.random.split(key, 3)
        combos = jax.random.permutation(k_combo, NUM_COMBOS)[:NUM_OBJECTS]
        cells = jax.random.permutation(k_cell, 16)[:NUM_OBJECTS]
        centres = jnp.linspace(1.5, 8.5, 4)
        pos = jnp.stack([centres[cells % 4], centres[cells // 4]], axis=-1)
        pos = pos + jax.random.uniform(k_jit, pos.shape, minval=-0.35, maxval=0.35)
        return combos.astype(jnp.int32), pos

    def _obs(self, agent, combos, obj_pos):
        offsets = (obj_pos - agent[None]) / self.size
        colour = jax.nn.one_hot(combos // len(SHAPES), len(COLOURS))
        shape = jax.nn.one_hot(combos % len(SHAPES), len(SHAPES))
        per_obj = jnp.concatenate([offsets, colour, shape], axis=-1)
        # per combination: present flag and offset (0 when absent)
        present = jnp.zeros((NUM_COMBOS,)).at[combos].set(1.0)
        slot_offset = jnp.zeros((NUM_COMBOS, 2)).at[combos].set(offsets)
        per_combo = jnp.concatenate([present[:, None], slot_offset], axis=-1)
        return jnp.concatenate([agent / (0.5 * self.size) - 1.0, per_combo.reshape(-1), per_obj.reshape(-1)])

    def state_from_layout(self, agent, combos, obj_pos) -> State:
        """An env state with the given agent position and objects (for tests and eval tasks)."""
        pipeline = {"agent": agent, "combos": combos, "obj_pos": obj_pos, "stopped": jnp.zeros((), bool)}
        state = State(
            pipeline_state=pipeline,
            obs=self._obs(agent, combos, obj_pos),
            reward=jnp.zeros(()),
            done=jnp.zeros(()),
            metrics={},
            info={},
        )
        return fix_dtypes(state)

    def reset(self, rng: jax.Array) -> State:
        k_agent, k_layout = jax.random.split(rng)
        agent = jnp.full((2,), 0.5 * self.size)
        agent = agent + jax.random.uniform(k_agent, (2,), minval=-1.0, maxval=1.0) * self.start_noise
        combos, obj_pos = self._layout(k_layout)
        return self.state_from_layout(agent, combos, obj_pos)

    def reset_for_goal(self, rng: jax.Array, goal_view: jax.Array) -> State:
        """s̃_0 ~ p_0 given that the goal's object is in the scene: a fresh layout in which, if the
        goal's combination was not drawn, it replaces one of the three at random."""
        k_reset, k_slot = jax.random.split(rng)
        s0 = self.reset(k_reset)
        combos = s0.pipeline_state["combos"]
        goal = self.goal_combo(goal_view).astype(combos.dtype)
        slot = jax.random.randint(k_slot, (), 0, NUM_OBJECTS)
        combos = jnp.where((combos == goal).any(), combos, combos.at[slot].set(goal))
        return self.state_from_layout(s0.pipeline_state["agent"], combos, s0.pipeline_state["obj_pos"])

    def step(self, state: State, action: jax.Array) -> State:
        p = state.pipeline_state
        a = p["agent"]
        target = jnp.clip(a + jnp.clip(action, -1.0, 1.0), 0.0, self.size)
        stopped = p["stopped"]
        if self.stop_at_object:
            # the agent stops at the first object its move passes within touch_radius of
            move = target - a
            t = jnp.clip((p["obj_pos"] - a) @ move / (move @ move + 1e-9), 0.0, 1.0)  # [3]
            closest = a + t[:, None] * move
            hit = jnp.linalg.norm(p["obj_pos"] - closest, axis=-1) <= self.touch_radius
            first = jnp.argmin(jnp.where(hit, t, jnp.inf))
            target = jnp.where(hit.any(), p["obj_pos"][first], target)
            target = jnp.where(stopped, a, target)
            stopped = stopped | hit.any()
        return state.replace(
            pipeline_state={**p, "agent": target, "stopped": stopped},
            obs=self._obs(target, p["combos"], p["obj_pos"]),
        )

    # -- goal contract --------------------------------------------------------------------
    def touched(self, view: jax.Array) -> jax.Array:
        """One-hot of the combination the agent is at (within touch_radius); zeros when at none."""
        return jax.nn.one_hot(jnp.argmin(view, axis=-1), NUM_COMBOS) * self.goal_valid(view)[..., None]

    def disc_features(self, view: jax.Array) -> jax.Array:
        present = view < ABSENT
        if self.disc_mode == "touched":
            return self.touched(view)
        if self.disc_mode in ("centred", "touch"):  # distances relative to the scene's mean and spread
            n = present.sum(-1, keepdims=True)
            mean = jnp.sum(jnp.where(present, view, 0.0), -1, keepdims=True) / n
            var = jnp.sum(jnp.where(present, (view - mean) ** 2, 0.0), -1, keepdims=True) / n
            centred = jnp.where(present, (view - mean) / (jnp.sqrt(var) + 1.0), 0.0)
            if self.disc_mode == "centred":
                return centred
            # "touch": plus a one-hot of the combination the agent is at (zeros when at none)
            return jnp.concatenate([centred, self.touched(view)], axis=-1)
        if self.disc_mode == "nearest":
            nearest = jax.nn.one_hot(jnp.argmin(view, axis=-1), NUM_COMBOS)
            return nearest * jnp.exp(-0.5 * (view / self.proximity_temperature) ** 2)
        logits = jnp.where(view < ABSENT, -(view**2) / self.proximity_temperature, -jnp.inf)
        return jax.nn.softmax(logits, axis=-1)

    @property
    def disc_feature_bounds(self) -> tuple:
        if self.disc_mode == "centred":
            return (-2.0,) * NUM_COMBOS, (2.0,) * NUM_COMBOS
        if self.disc_mode == "touched":
            return (0.0,) * NUM_COMBOS, (1.0,) * NUM_COMBOS
        if self.disc_mode == "touch":
            return (-2.0,) * NUM_COMBOS + (0.0,) * NUM_COMBOS, (2.0,) * NUM_COMBOS + (1.0,) * NUM_COMBOS
        return (0.0,) * NUM_COMBOS, (1.0,) * NUM_COMBOS

    def goal_view(self, state: State) -> jax.Array:
        p = state.pipeline_state
        dist = jnp.linalg.norm(p["obj_pos"] - p["agent"][None], axis=-1)  # [3]
        view = jnp.full((NUM_COMBOS,), ABSENT, jnp.float32)
        return view.at[p["combos"]].set(jnp.minimum(dist, ABSENT))

    def goal_valid(self, view: jax.Array) -> jax.Array:
        """A state renders to a goal only where the agent is at an object (within touch_radius)."""
        return view.min(-1) <= self.touch_radius

    @staticmethod
    def goal_combo(view: jax.Array) -> jax.Array:
        """The combination a view renders to: the nearest object's."""
        return jnp.argmin(view, axis=-1)

    def render_goal(self, view: jax.Array, mode: str = "code") -> jax.Array:
        combo = self.goal_combo(view)
        if mode == "code":
            return combo_code(combo)
        if mode == "image":
            return shape_image(combo, BACKGROUNDS["grey"])
        if mode == "image_white":
            return shape_image(combo, BACKGROUNDS["white"])
        raise ValueError(f"colour_shape has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode in ("image", "image_white"):
            return GoalSpec(shape=(IMAGE_SIZE, IMAGE_SIZE, 3), kind="image")
        n = len(COLOURS) + len(SHAPES)
        return GoalSpec(shape=(n,), kind="vector", low=(0.0,) * n, high=(1.0,) * n)

    def goal_distance(self, achieved_view, goal_view):
        combo = jnp.broadcast_to(self.goal_combo(goal_view), achieved_view.shape[:-1])
        d = jnp.take_along_axis(achieved_view, combo[..., None], axis=-1)[..., 0]
        return d / self.distance_scale

    def success(self, achieved_view, goal_view):
        return self.goal_distance(achieved_view, goal_view) * self.distance_scale <= self.success_radius

    def in_goal_set(self, views, name: str):
        self.check_goal_set(name)
        return self.goal_combo(views) == BLUE_CIRCLE

    def view_of_combo(self, combo: jax.Array) -> jax.Array:
        """A goal view that renders to ``combo`` (distance 0 to it, the others absent)."""
        return jnp.where(jnp.arange(NUM_COMBOS) == combo[..., None], 0.0, ABSENT).astype(jnp.float32)

    def sample_goal_views(self, key, n):
        return self.view_of_combo(jax.random.randint(key, (n,), 0, NUM_COMBOS))

    def goal_table_views(self) -> jax.Array:
        """Every goal is one of the NUM_COMBOS combinations: one view per combination."""
        return self.view_of_combo(jnp.arange(NUM_COMBOS))

    def goal_index(self, view: jax.Array) -> jax.Array:
        return self.goal_combo(view).astype(jnp.int32)

    def eval_tasks(self, key: jax.Array, n: int, goal_set: Optional[str] = None):
        """Fresh layouts, the goal naming one of their three objects at random; with
        ``goal_set="blue_circle"`` one object of every layout is the blue circle, and it is the goal."""
        if goal_set is not None:
            self.check_goal_set(goal_set)
        k_reset, k_pick = jax.random.split(key)
        s0 = jax.vmap(self.reset)(jax.random.split(k_reset, n))
        combos = s0.pipeline_state["combos"]  # [n, 3]
        if goal_set == "blue_circle":
            has = (combos == BLUE_CIRCLE).any(-1)
            combos = combos.at[:, 0].set(jnp.where(has, combos[:, 0], BLUE_CIRCLE))
            s0 = jax.vmap(self.state_from_layout)(
                s0.pipeline_state["agent"], combos, s0.pipeline_state["obj_pos"]
            )
            target = jnp.full((n,), BLUE_CIRCLE)
        else:
            pick = jax.random.randint(k_pick, (n,), 0, NUM_OBJECTS)
            target = jnp.take_along_axis(combos, pick[:, None], axis=1)[:, 0]
        return s0, self.view_of_combo(target)
