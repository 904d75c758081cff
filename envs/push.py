"""Object manipulation (paper §5, B.2): a point agent pushes one of two coloured, shaped blocks.

Arena ``[0, 10]²``. The agent is a point; its action is a displacement in ``[-1, 1]²`` (as in
nav2d), applied in ``SUBSTEPS`` equal sub-moves so that it cannot jump through a block. Two
blocks (discs of radius ``block_radius``) with two distinct colour-shape combinations, drawn per
episode from ``colours × shapes`` (default the 2×2 subset red/green × circle/square), lie at
fresh positions every episode: the agent starts near the centre (± ``start_noise``), each block
at a random angle and ``block_min_dist``..``block_max_dist`` from it (within reach, so that
π_μ's random first skills already touch blocks), the blocks ``block_separation`` apart.

Pushing: whenever the agent comes closer than ``block_radius`` to a block's centre, the block is
put at contact distance ahead of the agent along its move (a shovel: ``push="ahead"``, the
default; a block pushed straight stays in front, and it follows turns of up to ~75° a sub-move),
then clipped to the walls (its centre stays in ``[r, 10 - r]``); an agent pressing a block into a
wall is put back at contact distance. ``push="contact"`` pushes along the agent→block line
instead (a point pushing a disc: off-centre hits deflect the block and the agent slides past; far
harder to learn). Blocks do not collide with each other. Path length 20 (Table 2).

Observation: the agent's position, and per block its offset from the agent, its position and its
colour and shape one-hots (positions / 5 - 1, offsets / 5).

Goal view (what q_φ sees, what goals are rendered from, where distances are measured): one slot
per colour-shape combination, zeros for the combinations absent from the episode. It holds no
agent position, so that π_μ's skills (reward log q_φ(ω|view)) can only be told apart by what
happens to the blocks. ``view_mode``:

* ``"target"`` (default): ``(present, x, y, moved_most)`` — the block's position and a 0/1 flag
  on the block that moved most from its start (the lower slot on a tie). The view of "block c
  pushed to p" is then the same whatever c's start was, so π_θ reaching its goal from its own
  fresh layout looks to q_φ like π_μ's outcome (the distractor's position aside);
* ``"moved"``: ``(present, x, y, tanh(|moved|))``; ``"displacement"``: ``(present, x, y,
  tanh(dx), tanh(dy))`` — these tell q_φ how far / which way the block went, which depends on the
  start and so is not what a goal "block c at p" fixes (they were tried: see experiments/push.py).

Goal (``render_goal(view, "state")``, a vector): colour one-hot, shape one-hot of the block that
moved most (the first present block where none moved), then the x-y of its position.

What q_φ sees (``disc_features``): with ``disc_view="goal"`` (default) that same goal vector and
nothing else — not the distractor, not where the block started — so that π_θ putting block c at
p from its own fresh layout gives q_φ exactly the input of π_μ's outcome it was asked to reach;
``disc_view="view"`` hands q_φ the whole view.

Metric: ``goal_distance`` is the distance of the goal's block (the goal's colour-shape) to the
goal position, over 10; ``success`` is that distance below ``success_radius`` / 10. Where the
achieved view lacks the goal's block, its slot reads position (0, 0) and the distance is
measured from there. π_θ's layouts never lack it: ``eval_tasks`` and, in training,
``reset_for_goal`` (p_0 with the goal's colour-shape swapped in where it was not drawn) always
hold the goal's block.
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

COLOURS = ("red", "green", "blue")
SHAPES = ("circle", "square", "triangle")
SUBSTEPS = 4
VIEW_FIELDS = {
    "target": ("present", "x", "y", "moved_most"),
    "moved": ("present", "x", "y", "moved"),
    "displacement": ("present", "x", "y", "dx", "dy"),
}


class ObjectPush(GoalEnv):
    name = "push"
    render_modes = ("state",)
    default_render = "state"
    has_success = True

    # CPU default (session 15): 4.8M env steps in ~16 min with two runs sharing the 2-core CPU
    # (experiments/push.py; its results say what it reaches). K = 8 skills reach q_φ accuracy
    # ~0.8-0.9; α = 0.05 (0.2 kept π_μ near-random). π_θ ends nearer its goal than doing nothing
    # (on 3 of 3 seeds) only with 128-unit nets, 4.8M env steps and a quarter of its batch from
    # π_μ's episodes relabelled with their own goal (theta_mu_share); with 64 units, no share or
    # 2.4M steps it was no better than doing nothing.
    preset = {
        "num_skills": 8,
        "num_envs": 32,
        "updates_per_step": 64,
        "buffer_size": 100_000,
        "total_env_steps": 4_800_000,
        "steps_per_call": 5,
        "eval_every": 40,
        "checkpoint_every": 500,
        "theta_mu_share": 0.25,
        "sac": {"hidden": 128, "batch_size": 128, "alpha": 0.05},
        "disc": {"hidden": 64},
    }

    def __init__(
        self,
        size: float = 10.0,
        episode_length: int = 20,
        num_colours: int = 2,
        num_shapes: int = 2,
        block_radius: float = 0.75,
        start_noise: float = 0.5,
        block_min_dist: float = 1.0,
        block_max_dist: float = 1.3,
        block_separation: float = 1.6,
        goal_margin: float = 1.0,
        success_radius: float = 1.0,
        view_mode: str = "target",
        view_move_scale: float = 1.0,
        push: str = "ahead",
        disc_view: str = "goal",
    ):
        if not (1 <= num_colours <= len(COLOURS) and 1 <= num_shapes <= len(SHAPES)):
            raise ValueError(f"num_colours/num_shapes must be in 1..3, got {num_colours}, {num_shapes}")
        if num_colours * num_shapes < 2:
            raise ValueError("push needs at least two colour-shape combinations")
        self.size = float(size)
        self.episode_length = int(episode_length)
        self.colours = COLOURS[:num_colours]
        self.shapes = SHAPES[:num_shapes]
        self.num_slots = num_colours * num_shapes  # slot = colour * num_shapes + shape
        self.radius = float(block_radius)
        self.start_noise = float(start_noise)
        self.block_min_dist = float(block_min_dist)
        self.block_max_dist = float(block_max_dist)
        self.block_separation = float(block_separation)
        self.goal_margin = float(goal_margin)
        self.success_radius = float(success_radius)
        self.distance_scale = self.size
        if view_mode not in VIEW_FIELDS:
            raise ValueError(f"view_mode must be one of {sorted(VIEW_FIELDS)}, got {view_mode!r}")
        self.view_mode = view_mode
        self.slot_fields = len(VIEW_FIELDS[view_mode])
        self.view_move_scale = float(view_move_scale)
        if push not in ("ahead", "contact"):
            raise ValueError(f"push must be 'ahead' or 'contact', got {push!r}")
        self.push = push
        if disc_view not in ("goal", "view"):
            raise ValueError(f"disc_view must be 'goal' or 'view', got {disc_view!r}")
        self.disc_view = disc_view
        L = self.size
        if view_mode in ("moved", "target"):
            low, high = (0.0, 0.0, 0.0, 0.0), (1.0, L, L, 1.0)
        else:
            low, high = (0.0, 0.0, 0.0, -1.0, -1.0), (1.0, L, L, 1.0, 1.0)
        self.view_low = low * self.num_slots
        self.view_high = high * self.num_slots

    # -- helpers --------------------------------------------------------------------------
    @property
    def num_colours(self) -> int:
        return len(self.colours)

    @property
    def num_shapes(self) -> int:
        return len(self.shapes)

    def slot_of(self, colour: int, shape: int) -> int:
        return colour * self.num_shapes + shape

    def _block_onehots(self, slots):
        colour = jax.nn.one_hot(slots // self.num_shapes, self.num_colours)
        shape = jax.nn.one_hot(slots % self.num_shapes, self.num_shapes)
        return colour, shape

    def _obs(self, ps):
        half = 0.5 * self.size
        agent, blocks = ps["agent"], ps["blocks"]
        colour, shape = self._block_onehots(ps["slots"])
        per_block = jnp.concatenate([(blocks - agent) / half, blocks / half - 1.0, colour, shape], axis=-1)
        return jnp.concatenate([agent / half - 1.0, per_block.reshape(-1)])

    def _push(self, agent, block, move):
        """One sub-move: a block closer than r to the agent goes to contact distance ahead of it
        (along the move for ``push="ahead"``, along the agent→block line for ``"contact"``), is
        clipped to the walls, and the agent is put back at contact distance if a wall stopped it."""
        r = self.radius
        d = block - agent
        dist = jnp.linalg.norm(d)
        mnorm = jnp.linalg.norm(move)
        along_move = move / jnp.where(mnorm > 1e-6, mnorm, 1.0)
        along_line = jnp.where(dist > 1e-6, d / jnp.where(dist > 1e-6, dist, 1.0), jnp.array([1.0, 0.0]))
        if self.push == "ahead":
            u = jnp.where(mnorm > 1e-6, along_move, along_line)
        else:
            u = jnp.where(dist > 1e-6, along_line, jnp.where(mnorm > 1e-6, along_move, along_line))
        touch = dist < r
        block = jnp.where(touch, jnp.clip(agent + r * u, r, self.size - r), block)
        # the wall may have stopped the block: keep the agent out of it
        d2 = agent - block
        dist2 = jnp.linalg.norm(d2)
        u2 = jnp.where(dist2 > 1e-6, d2 / jnp.where(dist2 > 1e-6, dist2, 1.0), -u)
        agent = jnp.where(touch & (dist2 < r - 1e-6), jnp.clip(block + r * u2, 0.0, self.size), agent)
        return agent, block

    def physics(self, agent, blocks, action):
        """``(agent [2], blocks [2, 2], action [2]) -> (agent, blocks)`` after one step."""
        move = jnp.clip(action, -1.0, 1.0) / SUBSTEPS

        def sub_move(_, carry):
            agent, blocks = carry
            agent = jnp.clip(agent + move, 0.0, self.size)
            new_blocks = []
            for i in range(blocks.shape[0]):
                agent, b = self._push(agent, blocks[i], move)
                new_blocks.append(b)
            return agent, jnp.stack(new_blocks)

        return jax.lax.fori_loop(0, SUBSTEPS, sub_move, (agent, blocks))

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 2 + 2 * (4 + self.num_colours + self.num_shapes)

    @property
    def action_size(self) -> int:
        return 2

    def make_state(self, agent, blocks, slots, start=None) -> State:
        """A state with the agent and blocks at known places (``slots``: colour-shape indices)."""
        agent = jnp.asarray(agent, jnp.float32)
        blocks = jnp.asarray(blocks, jnp.float32)
        start = blocks if start is None else jnp.asarray(start, jnp.float32)
        ps = {"agent": agent, "blocks": blocks, "start": start, "slots": jnp.asarray(slots, jnp.int32)}
        state = State(pipeline_state=ps, obs=self._obs(ps), reward=jnp.zeros(()), done=jnp.zeros(()),
                      metrics={}, info={})
        return fix_dtypes(state)

    def reset(self, rng: jax.Array) -> State:
        k_agent, k_slots, k_ang, k_rad = jax.random.split(rng, 4)
        centre = jnp.full((2,), 0.5 * self.size)
        agent = centre + jax.random.uniform(k_agent, (2,), minval=-1.0, maxval=1.0) * self.start_noise
        slots = jax.random.choice(k_slots, self.num_slots, (2,), replace=False)
        # blocks in a ring around the agent; 16 candidate pairs, the first well-separated one wins
        n = 16
        ang = jax.random.uniform(k_ang, (n, 2), minval=0.0, maxval=2 * jnp.pi)
        rad = jax.random.uniform(k_rad, (n, 2), minval=self.block_min_dist, maxval=self.block_max_dist)
        cand = agent + rad[..., None] * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)  # [n, 2, 2]
        lo, hi = self.goal_margin, self.size - self.goal_margin
        cand = jnp.clip(cand, lo, hi)
        sep = jnp.linalg.norm(cand[:, 0] - cand[:, 1], axis=-1)
        far = jnp.all(jnp.linalg.norm(cand - agent, axis=-1) >= self.radius + 0.2, axis=-1)
        ok = (sep >= self.block_separation) & far
        blocks = cand[jnp.argmax(ok)]
        return self.make_state(agent, blocks, slots)

    def reset_for_goal(self, rng: jax.Array, goal_view: jax.Array) -> State:
        """s̃_0 ~ p_0 given that the goal's block is in the scene (as in ``eval_tasks``): a fresh
        layout in which, if the goal's colour-shape was not drawn, it replaces one of the two
        blocks at random. Without this, half of π_θ's training episodes (2 of 4 combinations per
        layout) hold no block its goal names, and nothing it does there can reach the goal."""
        k_reset, k_slot = jax.random.split(rng)
        s0 = self.reset(k_reset)
        ps = s0.pipeline_state
        slots = ps["slots"]
        goal = self.goal_slot(goal_view).astype(slots.dtype)
        i = jax.random.randint(k_slot, (), 0, 2)
        slots = jnp.where((slots == goal).any(), slots, slots.at[i].set(goal))
        return self.make_state(ps["agent"], ps["blocks"], slots)

    def step(self, state: State, action: jax.Array) -> State:
        ps = state.pipeline_state
        agent, blocks = self.physics(ps["agent"], ps["blocks"], action)
        ps = {**ps, "agent": agent, "blocks": blocks}
        return state.replace(pipeline_state=ps, obs=self._obs(ps))

    # -- goal contract --------------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        ps = state.pipeline_state
        disp = (ps["blocks"] - ps["start"]) / self.view_move_scale
        if self.view_mode == "target":
            # which of the two blocks moved most (the lower slot on a tie), as a 0/1 flag
            score = jnp.linalg.norm(disp, axis=-1) - 1e-4 * ps["slots"]
            disp = jax.nn.one_hot(jnp.argmax(score), 2)[:, None]
        elif self.view_mode == "moved":
            disp = jnp.tanh(jnp.linalg.norm(disp, axis=-1, keepdims=True))  # squashed into [0, 1)
        else:
            disp = jnp.tanh(disp)
        per_block = jnp.concatenate([jnp.ones((2, 1)), ps["blocks"], disp], axis=-1)  # [2, fields]
        view = jnp.zeros((self.num_slots, self.slot_fields)).at[ps["slots"]].set(per_block)
        return view.reshape(-1)

    def _slots(self, view):
        return view.reshape(view.shape[:-1] + (self.num_slots, self.slot_fields))

    def moved(self, view: jax.Array) -> jax.Array:
        """``[..., d] -> [..., slots]``: how far each block moved from its start."""
        s = self._slots(view)
        if self.view_mode == "target":
            return s[..., 3]  # 1 for the block that moved most, 0 elsewhere
        m = s[..., 3] if self.view_mode == "moved" else jnp.linalg.norm(jnp.arctanh(jnp.clip(s[..., 3:5], -0.999999, 0.999999)), axis=-1)
        return self.view_move_scale * jnp.arctanh(jnp.clip(m, 0.0, 0.999999)) if self.view_mode == "moved" else self.view_move_scale * m

    def goal_slot(self, view: jax.Array) -> jax.Array:
        """``[..., d] -> int[...]``: the slot of the block that moved most (the first present
        block where none moved)."""
        s = self._slots(view)
        score = jnp.where(s[..., 0] > 0.5, self.moved(view), -1.0)
        return jnp.argmax(score, axis=-1)

    def render_goal(self, view: jax.Array, mode: str = "state") -> jax.Array:
        if mode != "state":
            raise ValueError(f"push has no goal render {mode!r}; choose one of {self.render_modes}")
        return self.goal_vector(view)

    def goal_vector(self, view: jax.Array) -> jax.Array:
        """``[..., d] -> [..., k + 2]``: colour one-hot, shape one-hot and x-y of the block that
        moved most (the goal rendered from the view, batched)."""
        slot = self.goal_slot(view)
        pos = jnp.take_along_axis(self._slots(view)[..., 1:3], slot[..., None, None], axis=-2)[..., 0, :]
        colour, shape = self._block_onehots(slot)
        return jnp.concatenate([colour, shape, pos], axis=-1).astype(jnp.float32)

    # -- what q_φ sees ----------------------------------------------------------------------
    def disc_features(self, view: jax.Array) -> jax.Array:
        """``disc_view="goal"`` (default): q_φ sees the goal that the view renders to — which block
        moved most and where it is — and nothing else (not the distractor, not the start), so that
        π_θ putting block c at p looks to q_φ exactly like π_μ's outcome it was asked to reach.
        ``disc_view="view"``: the whole view."""
        return self.goal_vector(view) if self.disc_view == "goal" else view

    @property
    def disc_feature_bounds(self) -> tuple:
        if self.disc_view == "goal":
            spec = self.goal_spec("state")
            return tuple(spec.low), tuple(spec.high)
        return tuple(self.view_low), tuple(self.view_high)

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        k = self.num_colours + self.num_shapes
        return GoalSpec(shape=(k + 2,), kind="vector", low=(0.0,) * k + (0.0, 0.0),
                        high=(1.0,) * k + (self.size, self.size))

    def goal_distance(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        achieved_view, goal_view = jnp.broadcast_arrays(achieved_view, goal_view)
        slot = self.goal_slot(goal_view)[..., None, None]
        a = jnp.take_along_axis(self._slots(achieved_view)[..., 1:3], slot, axis=-2)[..., 0, :]
        g = jnp.take_along_axis(self._slots(goal_view)[..., 1:3], slot, axis=-2)[..., 0, :]
        return jnp.linalg.norm(a - g, axis=-1) / self.distance_scale

    def success(self, achieved_view: jax.Array, goal_view: jax.Array) -> jax.Array:
        return self.goal_distance(achieved_view, goal_view) < self.success_radius / self.distance_scale

    def goal_view_for(self, state: State, target: jax.Array, goal_pos: jax.Array) -> jax.Array:
        """The view of ``state`` (a single state) once block ``target`` (0 or 1) sits at ``goal_pos``."""
        ps = state.pipeline_state
        start = ps["blocks"][target]
        # a goal on the block's start would tie with the other block: nudge it (the goal block moved most)
        goal_pos = jnp.where(jnp.linalg.norm(goal_pos - start) < 1e-3, start + jnp.array([1e-3, 0.0]), goal_pos)
        blocks = ps["blocks"].at[target].set(goal_pos)
        moved_state = state.replace(pipeline_state={**ps, "blocks": blocks, "start": ps["blocks"]})
        return self.goal_view(moved_state)

    def eval_tasks(self, key: jax.Array, n: int, goal_set: Optional[str] = None):
        """Fresh layouts; the goal: one of its two blocks (uniform) at a uniform position in
        ``[goal_margin, 10 - goal_margin]²``."""
        if goal_set is not None:
            self.check_goal_set(goal_set)
        k_reset, k_target, k_pos = jax.random.split(key, 3)
        s0 = jax.vmap(self.reset)(jax.random.split(k_reset, n))
        target = jax.random.randint(k_target, (n,), 0, 2)
        pos = jax.random.uniform(k_pos, (n, 2), minval=self.goal_margin, maxval=self.size - self.goal_margin)
        return s0, jax.vmap(self.goal_view_for)(s0, target, pos)

    def sample_goal_views(self, key: jax.Array, n: int) -> jax.Array:
        return self.eval_tasks(key, n)[1]
