"""MuJoCo goal environments on brax: ``halfcheetah`` and ``swimmer`` (paper §4, Fig. 5(d-e)).

Each wraps a brax env built with ``exclude_current_positions_from_observation=False`` (π_θ must
know where it is to follow a trajectory of positions) and adds the goal contract of
:mod:`envs.base`. The paper's MuJoCo goals are *trajectories*: g_t = Render(s_{t+1}) for
t < T, T = 50 (Table 2), so the presets train with ``goal_mode="trajectory"``.

* ``halfcheetah``: the view is the torso position (x, z) (x forward, z up), read from the root
  slide joints: (q[0], z₀ + q[1]), which is ``pipeline_state.x.pos[0]``'s x and z.
* ``swimmer``: the view is the tip (front segment) position, the two slider joints ``q[0:2]``
  (x, y in the plane it swims in). brax supports the swimmer on the ``generalized`` backend only.

Render modes: ``image`` (default) is a 50×50×3 float32 image of a Gaussian blob at the view's
place inside a fixed per-env view box (positions outside the box are clipped to its border);
``state`` is the raw 2-d view (a vector goal).

The view boxes were measured with 50-step rollouts (brax generalized; 32 envs with uniform random
actions and 128 open-loop bang-bang sinusoidal gaits, 0.3-4 Hz, random per-joint phases, as a
stand-in for a running policy; ``/tmp/box.py`` in the commit's report):

* halfcheetah (dt 0.05 s, 50 steps = 2.5 s): random actions reach x ∈ [-1.4, 1.5],
  z ∈ [0.21, 0.91]; the gaits x ∈ [-3.3, 3.5], z ∈ [-0.07, 1.96] (flips and hops). A trained runner
  (~8-10 m/s in brax) would cover 20-25 m, far more than GPIM's skills will on a CPU budget; the box
  x ∈ [-5, 15], z ∈ [-0.5, 2.0] leaves 3× the gaits' reach forward and 1.5× backward. One pixel is
  0.4 m in x and 0.05 m in z.
* swimmer (dt 0.04 s): the view is the *tip*, which swings on a circle when the body turns, so even
  random actions move it by up to 0.9 (x ∈ [-0.39, 0.40], y ∈ [-0.92, 1.04]); the gaits reach
  x ∈ [-0.55, 0.99], y ∈ [-1.24, 1.08]. The box is [-1.5, 1.5]².

Positions outside the box are clipped to its border in the image render (the state render and the
distances use the raw views).

``distance_scale`` is the diagonal of the view box (halfcheetah √(20² + 2.5²) ≈ 20.16, swimmer
3√2 ≈ 4.24): the largest distance between two views inside the box is then 1, as for nav2d,
whose scale is its arena's side. For the halfcheetah this makes typical distances small (a random
policy's whole reach is ≈ 0.15), so compare runs against baselines (random / do-nothing policies)
rather than against nav2d's numbers.

Reset on the ``mjx`` backend (``template_reset``, on by default): brax's reset samples q and q̇
and then runs ``mjx.forward``, a second copy of the forward dynamics in every compiled train call
(1.4 s of its 30.3 s of compile on this CPU, mostly lowering; ``benchmarks/RESULTS.md``, issue 5, P4). ``mjx.step`` recomputes every derived quantity (kinematics,
inertia, contacts, constraints) from qpos, qvel and ctrl before it integrates, so a reset only has
to set q and q̇: the rest of s_0's ``pipeline_state`` is a template made once on the host (MuJoCo's
C ``mj_forward`` at ``sys.init_q``, then ``mjx.put_data``); see :func:`template_pipeline_init`.
The observation ([q, q̇]) and the view of s_0 are exact, and so is every state from s_1 on
(``tests/test_mujoco.py``). Only s_0's derived fields (``x``, ``xd``, contacts, ...) are those of
``init_q`` rather than of the noisy q; GPIM reads none of them (it ignores brax's own rewards; the
first step's brax reward, which reads s_0's ``x``, is off). ``template_reset=False`` restores
brax's reset.

Backend: ``"auto"`` picks ``mjx`` when ``jax.default_backend() == "gpu"`` and ``generalized``
otherwise (on this 2-core CPU generalized steps the halfcheetah ~1.7× faster than mjx, and
compiles ~15% faster).
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp

from envs import _brax_compat
from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

IMAGE_SIZE = 50


def template_pipeline_init(sys):
    """brax's mjx ``pipeline_init(q, qd)`` (``brax.mjx.pipeline.init``) without tracing
    ``mjx.forward``: every derived field comes from one host-side ``mj_forward`` at
    ``sys.init_q``; q and q̇ are the given ones. ``act`` / ``ctrl`` fall back to brax's init."""
    import mujoco
    import numpy as np
    from brax.base import Motion, Transform
    from brax.mjx import pipeline
    from brax.mjx.base import State as PipelineState
    from mujoco import mjx

    m = sys.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(sys.init_q)
    mujoco.mj_forward(m, d)
    data = mjx.put_data(m, d)
    # the tail of brax.mjx.pipeline.init (after its mjx.forward), once, on the template
    cvel = Motion(vel=data.cvel[1:, 3:], ang=data.cvel[1:, :3])
    offset = Transform.create(pos=data.xpos[1:, :] - data.subtree_com[np.asarray(sys.body_rootid)[1:]])
    fields = dict(data.__dict__, contact=pipeline._reformat_contact(sys, data.contact))
    template = PipelineState(q=data.qpos, qd=data.qvel, x=Transform(pos=data.xpos[1:], rot=data.xquat[1:]),
                             xd=offset.vmap().do(cvel), **fields)
    template = jax.tree_util.tree_map(np.asarray, template)  # host constants: no device buffers captured

    def init(q, qd, act=None, ctrl=None):
        if act is not None or ctrl is not None:
            return pipeline.init(sys, q, qd, act, ctrl)
        return template.replace(q=q, qd=qd, qpos=q, qvel=qd)

    return init


def box_blob_image(
    view: jax.Array,
    low: Sequence[float],
    high: Sequence[float],
    image_size: int = IMAGE_SIZE,
    sigma_px: float = 2.0,
    colour=(0.9, 0.15, 0.15),
    background=(1.0, 1.0, 1.0),
) -> jax.Array:
    """A ``[H, W, 3]`` float32 image in [0, 1] of a Gaussian blob at the 2-d ``view`` inside the
    box ``[low, high]`` (first coordinate to the right, second upwards; clipped to the box).

    Separable: the blob is the outer product of two 1-D Gaussians over pixel centres.
    """
    low = jnp.asarray(low, jnp.float32)
    high = jnp.asarray(high, jnp.float32)
    u = jnp.clip((jnp.asarray(view, jnp.float32) - low) / (high - low), 0.0, 1.0) * image_size
    centres = jnp.arange(image_size, dtype=jnp.float32) + 0.5  # pixel centres, in pixels
    gx = jnp.exp(-0.5 * ((centres - u[0]) / sigma_px) ** 2)  # columns: first coordinate, rightwards
    gy = jnp.exp(-0.5 * ((centres[::-1] - u[1]) / sigma_px) ** 2)  # rows: second coordinate, upwards
    blob = gy[:, None] * gx[None, :]
    colour = jnp.asarray(colour, jnp.float32)
    background = jnp.asarray(background, jnp.float32)
    return background + blob[..., None] * (colour - background)


def box_pixel_of(view, low, high, image_size: int = IMAGE_SIZE):
    """(row, col) of the pixel that contains ``view`` in :func:`box_blob_image`."""
    low = jnp.asarray(low, jnp.float32)
    high = jnp.asarray(high, jnp.float32)
    u = jnp.clip((jnp.asarray(view, jnp.float32) - low) / (high - low), 0.0, 1.0) * image_size
    col = jnp.clip(jnp.floor(u[0]), 0, image_size - 1)
    row = jnp.clip(jnp.floor(image_size - u[1]), 0, image_size - 1)
    return row.astype(jnp.int32), col.astype(jnp.int32)


def resolve_backend(backend: str) -> str:
    if backend == "auto":
        return "mjx" if jax.default_backend() == "gpu" else "generalized"
    return backend


class BraxGoalEnv(GoalEnv):
    """A brax env with a 2-d position view, image / state goals and trajectory-goal presets."""

    brax_name: str = ""
    backends: tuple = ("generalized", "mjx")
    render_modes = ("image", "state")
    default_render = "image"

    def __init__(self, backend: str = "auto", episode_length: int = 50, template_reset: bool = True,
                 **brax_kwargs):
        from brax import envs as brax_envs

        _brax_compat.apply()
        backend = resolve_backend(backend)
        if backend not in self.backends:
            raise ValueError(f"env {self.name!r} supports backends {self.backends}, got {backend!r}")
        self.brax_backend = backend
        self.episode_length = int(episode_length)
        self._env = brax_envs.get_environment(
            self.brax_name, backend=backend, exclude_current_positions_from_observation=False, **brax_kwargs
        )
        self.template_reset = bool(template_reset) and backend == "mjx"
        if self.template_reset:  # reset without tracing mjx.forward (module docstring)
            self._env.pipeline_init = template_pipeline_init(self._env.sys)
        self._dt = float(self._env.dt)  # brax computes it with jnp: read it once, outside any trace
        # brax's observation_size runs an *eager* reset (~30 s of op-by-op compiles on this CPU):
        # take the shape from a trace instead, once
        self._obs_size = int(jax.eval_shape(self._env.reset, jax.random.PRNGKey(0)).obs.shape[-1])
        self._action_size = int(self._env.action_size)
        low, high = jnp.asarray(self.view_low), jnp.asarray(self.view_high)
        self.distance_scale = float(jnp.linalg.norm(high - low))

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return self._obs_size

    @property
    def action_size(self) -> int:
        return self._action_size

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def backend(self) -> str:
        return self.brax_backend

    def reset(self, rng: jax.Array) -> State:
        state = self._env.reset(rng)
        # no termination (brax's halfcheetah and swimmer never set done): done stays 0
        return fix_dtypes(state.replace(done=jnp.zeros(())))

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        nxt = self._env.step(state, action)
        return fix_dtypes(nxt.replace(done=jnp.zeros_like(state.done)))

    # -- goal contract --------------------------------------------------------------------
    def render_goal(self, view: jax.Array, mode: str = "image") -> jax.Array:
        if mode == "image":
            return box_blob_image(view, self.view_low, self.view_high)
        if mode == "state":
            return jnp.asarray(view, jnp.float32)
        raise ValueError(f"{self.name} has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "image":
            return GoalSpec(shape=(IMAGE_SIZE, IMAGE_SIZE, 3), kind="image")
        return GoalSpec(shape=(2,), kind="vector", low=tuple(self.view_low), high=tuple(self.view_high))

    def pixel_of(self, view):
        """(row, col) of the blob's centre pixel for ``view`` in the image render."""
        return box_pixel_of(view, self.view_low, self.view_high)


# The CPU preset: Table 2's hidden 256 and T = 50, buffer 10k, with trajectory goals; few envs and
# updates so that `python -m gpim_jax train --env halfcheetah` ends in ~20-25 min on this 2-core
# CPU. Measured (halfcheetah, generalized backend, another job sharing the CPU, load ≈ 3): 604 env
# steps/s (both policies) after a ~75 s first compile, so 640k env steps (400 train steps) ≈ 18 min
# of training plus ~3 min of compiles and start-up. z_dim is Table 2's generative-factor dimension
# (used by encoder kind "vae" only; the image default is the spatial soft-argmax encoder).
# Learning rates and temperature: with Table 2's lr 1e-4 and a fixed α = 0.2, q_φ stayed at chance
# (accuracy 0.11 for K = 10) for 3M env steps on the GPU preset: the entropy bonus (policy entropy
# rose to 3.7) drowned rewards of ~0.001. A learned α (target entropy −|A|), SAC lr 3e-4 and q_φ lr
# 1e-3 lift q_φ off chance within 32k env steps on this CPU (0.16-0.17 at 160k: `python -m
# experiments.sweep --out runs/hc_tune/a --base halfcheetah --common '{"goal_render": "state",
# "total_env_steps": 160000, "updates_per_step": 64}' --variant la '{"sac.learn_alpha": true,
# "sac.lr": 3e-4, "disc.lr": 1e-3}'`), 0.31 at 640k with the preset (experiments/results/halfcheetah/cpu).
_MUJOCO_PRESET = {
    "goal_mode": "trajectory",
    "num_skills": 10,
    "num_envs": 16,
    "updates_per_step": 32,
    "buffer_size": 10_000,
    "total_env_steps": 640_000,
    "steps_per_call": 5,
    "eval_every": 50,
    "checkpoint_every": 100,
    "num_eval_goals": 16,
    "sac": {"hidden": 256, "lr": 3e-4, "batch_size": 256, "learn_alpha": True},
    "disc": {"hidden": 256, "lr": 1e-3},
}


# The GPU preset (applied on top of the CPU one when JAX sees an accelerator; backend mjx for the
# halfcheetah). An MJX step costs ~20 ms of latency whatever the batch up to ~1k envs, so the
# preset steps 1024 envs per policy and does 1024 updates of each learner per train step
# (UTD 0.02 per policy: 51k updates in 5.12M env steps).
_MUJOCO_GPU_PRESET = {
    "num_envs": 1024,
    "updates_per_step": 1024,
    "buffer_size": 1_000_000,
    "total_env_steps": 5_120_000,  # 50 train steps of 1024 envs × 50 steps × 2 policies
    "steps_per_call": 5,
    # the update loop's metrics read once per 64 updates (from a trial update; the same learning):
    # one H200, N = 2048, with --xla_gpu_autotune_max_solutions=4 (session 48): 25,400 env steps/s
    # against the default's 20,954, compile 26.8 s cold (benchmarks/RESULTS.md)
    "metrics_every": 64,
    "eval_every": 10,
    "checkpoint_every": 25,
    "num_eval_goals": 50,
    "sac": {"hidden": 256, "lr": 3e-4, "batch_size": 512, "learn_alpha": True},
    "disc": {"hidden": 256, "lr": 1e-3},
}


class HalfCheetah(BraxGoalEnv):
    """brax halfcheetah; view = torso (x, z)."""

    name = "halfcheetah"
    brax_name = "halfcheetah"
    view_names = ("torso x", "torso z")
    view_low = (-5.0, -0.5)
    view_high = (15.0, 2.0)
    # CPU preset: log q_φ floored at −5 (π_θ's reward and targets stay bounded once q_φ is sure).
    # Measured, paired, `python -m experiments.mujoco --env halfcheetah --out RUN [--overrides ...]`
    # on this CPU (session 7): metric II / random 1.16 → 0.72, 0.90 → 0.68, 0.77 → 0.97 on seeds
    # 0, 1, 2 (mean 0.94 → 0.79; below random on every seed only with the floor), so a weak gain
    # (experiments/results/halfcheetah/cpu_s7_floor/).
    # The GPU preset has no floor (never measured there). Since session 37 it has q_φ read the
    # step index (disc.time_input) and relabels a quarter of π_θ's batch in hindsight
    # (theta_hindsight 0.25): on one H100, seed 0, metric II 0.0104 → 0.00835 on π_μ's goals, 0.32×
    # random and 0.46× the state-L2 baseline (session 20 without them: 0.54×, 0.67×); one seed,
    # experiments/results/halfcheetah/gpu_s37_time_input_h25/ (its config.json is this preset).
    preset = {**_MUJOCO_PRESET, "encoder": {"z_dim": 4}, "disc": {**_MUJOCO_PRESET["disc"], "log_q_floor": -5.0}}
    gpu_preset = {**_MUJOCO_GPU_PRESET, "disc": {**_MUJOCO_GPU_PRESET["disc"], "log_q_floor": None, "time_input": True},
                  "theta_hindsight": 0.25}

    def __init__(self, backend: str = "auto", episode_length: int = 50, template_reset: bool = True,
                 **brax_kwargs):
        import mujoco

        super().__init__(backend, episode_length, template_reset, **brax_kwargs)
        m = self._env.sys.mj_model  # the torso's height at q = 0:
        self._torso_z0 = float(m.body_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")][2])

    def goal_view(self, state: State) -> jax.Array:
        # torso xyz = (q[0], 0, z₀ + q[1]): the root slides move it, the root hinge does not
        q = state.pipeline_state.q
        return jnp.stack([q[0], q[1] + self._torso_z0]).astype(jnp.float32)


class Swimmer(BraxGoalEnv):
    """brax swimmer (generalized backend only); view = tip (x, y) = q[0:2]."""

    name = "swimmer"
    view_names = ("tip x", "tip y")
    brax_name = "swimmer"
    backends = ("generalized",)
    view_low = (-1.5, -1.5)
    view_high = (1.5, 1.5)
    preset = {**_MUJOCO_PRESET, "encoder": {"z_dim": 3}}
    # The GPU preset since session 38: q_φ reads the step index, a quarter of π_θ's batch is
    # relabelled in hindsight, and the critic targets of both SACs are clipped to ±400
    # (sac.target_bound; without it π_θ's Q ran away to ~1e4 on this CPU, sessions 10 and 36).
    # On one H200, seed 0: metric II 0.0302 on π_μ's goals, 0.19× random and 0.39× the state-L2
    # baseline (session 22 without them: 0.23×, 0.68×);
    # experiments/results/swimmer/gpu_s38_time_input_h25_tb/ (its config.json is this preset).
    gpu_preset = {**_MUJOCO_GPU_PRESET, "disc": {**_MUJOCO_GPU_PRESET["disc"], "time_input": True},
                  "theta_hindsight": 0.25, "sac": {**_MUJOCO_GPU_PRESET["sac"], "target_bound": 400.0}}

    def __init__(self, backend: str = "auto", episode_length: int = 50, **brax_kwargs):
        # brax has no mjx swimmer: "auto" means generalized here, on GPU too
        super().__init__("generalized" if backend == "auto" else backend, episode_length, **brax_kwargs)

    def goal_view(self, state: State) -> jax.Array:
        return state.pipeline_state.q[:2].astype(jnp.float32)
