"""Fetch goal environment on MJX: the gripper of a Fetch arm follows 3-D trajectories.

No JAX-native Fetch exists; this one loads Gymnasium-Robotics' Fetch MJCF
(``gymnasium_robotics/envs/assets/fetch/reach.xml`` and its meshes, installed by
``pip install gymnasium-robotics``; nothing is downloaded at run time) into MuJoCo MJX
(``impl="jax"``) and drives it the way ``FetchReach`` does: an action ``a ∈ [-1, 1]^3`` moves the
mocap body to ``gripper_link.xpos + 0.05·a`` (metres) and the mocap weld pulls the gripper there
over ``n_substeps = 10`` physics steps of 4 ms (dt = 0.04 s per env step, as FetchReach's 20 × 2 ms;
``Fetch(n_substeps=20, timestep=0.002)`` is FetchReach's exact integration). The initial state is
FetchReach's: the mocap is put 0.2 m above its default target and the arm settles for 10 env steps
(done once on the host with MuJoCo's C engine, so ``reset`` is a constant, deterministic s_0;
``Fetch(reset_noise=r)`` instead starts each episode at a random point of p_0 ± r, see ``__init__``).

Changes to the MJCF, none of which changes what the gripper can do:

* contacts are off (``opt.disableflags |= CONTACT``; reaching needs none) and
  ``geom_margin`` / ``geom_gap`` are zeroed (MJX refuses non-zero ones);
* the joints that FetchReach never moves are removed (the base's three slides, damping 1e11,
  placed at FetchReach's initial slide values; the torso lift, held at its lower limit; the two
  head joints; the two blocked fingers): nv 15 -> 7 (the arm).

Why it used to be slow, and the fix: MJX's forward kinematics (``smooth.kinematics``) walks the
body tree depth by depth composing quaternions (``math.quat_mul`` / ``math.rotate``). On XLA:CPU
the fusion pass inlines each level's producer into its consumers, so the work grows
exponentially with the tree's depth: a synthetic 4-body hinge chain took 1.8 ms for 16 envs, an
8-body chain 22 s. Fetch's gripper hangs 13 bodies deep, and its kinematics alone took 1.2 s per
physics step (16 envs), 24 s per env step. Wrapping those two functions' results in
``jax.lax.optimization_barrier`` (an identity that fusion cannot see through) while MJX is traced
removes the blow-up (the 8-chain: 1.35 ms). The patch is scoped: :func:`_fusion_barriers` swaps
them in only while *this* env's reset / step are being traced, and restores them after.
Measured (reset + 50 steps, 16 vmapped envs, jit, this 2-core CPU shared with another job, nice 15):
before: reset + 2 steps took 48 s (≈ 1200 s for 50 steps), compile 77 s; with the barriers and
the full MJCF: 2.3 s (compile 53 s); with the barriers and the stripped model (this env): 1.7-1.9 s
(≈ 430 env steps/s), compile 37-39 s. Solver iterations were not the cause (iterations 1 /
ls_iterations 1 left the 48 s unchanged).

Two further settings, measured on this env (reset + 50 random-action steps, 16 envs; "dev" is the
largest difference of any grip position from the default-settings rollout):

=====================================  ==========  ================  =========
settings                               run         env steps/s       dev
=====================================  ==========  ================  =========
2 ms × 20, iterations 100 / ls 50      1.71 s      469               0
2 ms × 20, iterations 4 / ls 4         0.94 s      850               < 0.1 mm
2 ms × 20, iterations 2 / ls 2         0.87 s      924               0.1 mm
4 ms × 10, iterations 4 / ls 4 (used)  0.48 s      1681              4.3 mm
8 ms × 5, default iterations           0.45 s      1773              43 mm
=====================================  ==========  ================  =========

(compile ≈ 47 s in every case.) The Newton solver converges in a few iterations here (one weld
plus the joint limits), but vmapped while-loops run until the slowest env stops, so capping them
halves the cost; 4 ms steps keep the weld (solref time constant 0.02 s) well resolved. The view
box's diagonal is 3.2 m, so 4 mm is 0.001 of the distance scale.

Goal view: the ``robot0:grip`` site's world position (x, y, z), ``pipeline_state.site_xpos``.
Renders: ``image`` (default) is a 50×50×3 float32 image in [0, 1] holding three orthogonal
projections of the point inside the fixed view box, one per channel: channel 0 a Gaussian blob at
(x → columns, y → rows upwards), channel 1 at (x, z), channel 2 at (y, z), on a black background
(points outside the box are clipped to its border). ``state`` is the raw 3-d view.

The view box (:data:`VIEW_LOW` / :data:`VIEW_HIGH`) covers the reachable workspace measured with
100-step rollouts of constant actions in the 26 directions of {-1, 0, 1}^3 \\ 0 plus uniform random
actions (a throwaway script, not kept in the repo): the grip starts at
(1.342, 0.749, 0.573); the constant actions reach x ∈ [0.15, 1.75], y ∈ [-0.28, 1.77],
z ∈ [-0.17, 1.40] (with contacts off the gripper may pass through the floor and table); uniform
random actions stay within x ∈ [1.13, 1.60], y ∈ [0.68, 1.00], z ∈ [0.31, 0.93]. The box adds
~5 cm on each side: x ∈ [0.10, 1.80], y ∈ [-0.33, 1.82], z ∈ [-0.22, 1.45]; ``distance_scale``
is its diagonal (≈ 3.21 m), so a random policy's whole reach (≈ 0.47 m in x) is ≈ 0.15 of it.
"""

from __future__ import annotations

import contextlib
import os
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from envs.base import GoalEnv, GoalSpec, State, fix_dtypes

IMAGE_SIZE = 50
N_SUBSTEPS = 10
TIMESTEP = 0.004  # s; 10 × 4 ms = FetchReach's 0.04 s per env step (it uses 20 × 2 ms)
SOLVER_ITERATIONS = 4  # MuJoCo's defaults are 100 / 50; see the module docstring
LS_ITERATIONS = 4
ACTION_SCALE = 0.05  # metres of mocap displacement per unit action, as FetchReach
RESET_MOVES = 6  # with reset_noise: env steps toward the drawn start (up to 6 × 0.05 m per axis)
# the reachable workspace of the grip site (see the module docstring), metres, world frame
VIEW_LOW = (0.10, -0.33, -0.22)
VIEW_HIGH = (1.80, 1.82, 1.45)

_REMOVED_JOINTS = (
    "robot0:slide0", "robot0:slide1", "robot0:slide2", "robot0:torso_lift_joint",
    "robot0:head_pan_joint", "robot0:head_tilt_joint",
    "robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint",
)
_SLIDE_INIT = (0.4049, 0.48, 0.0)  # FetchReach's initial base slides
_TORSO_LIFT = 0.0386  # the torso lift's lower limit, where FetchReach's torso rests


def fetch_xml_path() -> str:
    """Path of Gymnasium-Robotics' FetchReach MJCF (installed with the package)."""
    import gymnasium_robotics

    return os.path.join(os.path.dirname(gymnasium_robotics.__file__), "envs", "assets", "fetch", "reach.xml")


def build_model(timestep: float = TIMESTEP):
    """The MuJoCo model of this env (see the module docstring for what differs from reach.xml)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(fetch_xml_path())
    base = spec.body("robot0:base_link")
    base.pos = [base.pos[0] + _SLIDE_INIT[0], base.pos[1] + _SLIDE_INIT[1], base.pos[2] + _SLIDE_INIT[2]]
    torso = spec.body("robot0:torso_lift_link")
    torso.pos = [torso.pos[0], torso.pos[1], torso.pos[2] + _TORSO_LIFT]
    for name in _REMOVED_JOINTS:
        spec.delete(spec.joint(name))
    m = spec.compile()
    m.geom_margin[:] = 0.0
    m.geom_gap[:] = 0.0
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.timestep = float(timestep)
    m.opt.iterations = SOLVER_ITERATIONS
    m.opt.ls_iterations = LS_ITERATIONS
    # FetchReach's reset_mocap_welds: the weld's relative pose is the identity (the mocap *is*
    # the gripper's target pose), not the pose between the two bodies at qpos0
    m.eq_data[0, :10] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    return m


@contextlib.contextmanager
def _fusion_barriers():
    """While active, MJX's quaternion compositions end in ``optimization_barrier`` (identity)."""
    from mujoco.mjx._src import math as mjx_math

    saved = {n: getattr(mjx_math, n) for n in ("quat_mul", "rotate")}

    def barrier(f):
        return lambda *a, **k: jax.lax.optimization_barrier(f(*a, **k))

    try:
        for n, f in saved.items():
            setattr(mjx_math, n, barrier(f))
        yield
    finally:
        for n, f in saved.items():
            setattr(mjx_math, n, f)


def _blob(u_a, u_b, image_size, sigma_px):
    """A ``[H, W]`` Gaussian blob, peak 1, at pixel coordinates (u_a rightwards, u_b upwards)."""
    centres = jnp.arange(image_size, dtype=jnp.float32) + 0.5
    ga = jnp.exp(-0.5 * ((centres - u_a) / sigma_px) ** 2)
    gb = jnp.exp(-0.5 * ((centres[::-1] - u_b) / sigma_px) ** 2)
    return gb[:, None] * ga[None, :]


def projection_image(view, low, high, image_size: int = IMAGE_SIZE, sigma_px: float = 2.0) -> jax.Array:
    """``[H, W, 3]`` float32: channel 0 the (x, y) blob, 1 the (x, z) blob, 2 the (y, z) blob."""
    low = jnp.asarray(low, jnp.float32)
    high = jnp.asarray(high, jnp.float32)
    u = jnp.clip((jnp.asarray(view, jnp.float32) - low) / (high - low), 0.0, 1.0) * image_size
    planes = ((0, 1), (0, 2), (1, 2))
    return jnp.stack([_blob(u[a], u[b], image_size, sigma_px) for a, b in planes], axis=-1)


def projection_pixels(view, low, high, image_size: int = IMAGE_SIZE):
    """``[3, 2]`` int32: (row, col) of each channel's peak pixel in :func:`projection_image`."""
    low = np.asarray(low, np.float32)
    high = np.asarray(high, np.float32)
    u = np.clip((np.asarray(view, np.float32) - low) / (high - low), 0.0, 1.0) * image_size
    out = []
    for a, b in ((0, 1), (0, 2), (1, 2)):
        col = int(np.clip(np.floor(u[a]), 0, image_size - 1))
        row = int(np.clip(np.floor(image_size - u[b]), 0, image_size - 1))
        out.append((row, col))
    return np.asarray(out, np.int32)


# CPU preset: trajectory goals (g_t = Render(s_{t+1})), T = 100 (Table 2 path length for fetch),
# Table 2's hidden 256 / lr 1e-4; few envs and updates so that a run ends in ~20 min on this CPU.
# 16 envs × 2 policies × 100 steps = 3,200 env steps per train step. Smoke run (`train --env fetch
# --total-env-steps 12800`, another job loading the CPU, load ≈ 4.4): the first call (2 train
# steps, compile included) took 111 s, then 793 env steps/s; 640k env steps (200 train steps) ≈
# 13.5 min of training plus ~3 min of compiles and evaluations. (With 2 ms × 20 physics steps and
# MuJoCo's default solver iterations the same smoke ran at 379 env steps/s.)
# Since session 35 the preset is the setting that follows the two parametric curves
# (experiments/results/fetch/README.md, session 35; 3 seeds): K = 64 skills, a quarter of each
# π_θ batch from π_μ's relabelled rollouts (theta_mu_share) and a quarter hindsight goals
# (theta_hindsight), and π_μ's training episodes at random speeds (mu_speed_min 0.1), without
# which π_θ moves at full speed whatever the goal and reads the goal's x barely at all.
PRESET = {
    "goal_mode": "trajectory",
    "num_skills": 64,
    "theta_mu_share": 0.25,
    "theta_hindsight": 0.25,
    "mu_speed_min": 0.1,
    "num_envs": 16,
    "updates_per_step": 32,
    "buffer_size": 10_000,
    "total_env_steps": 640_000,
    "steps_per_call": 2,
    "eval_every": 20,
    "checkpoint_every": 50,
    "num_eval_goals": 16,
    # learned α, SAC lr 3e-4, q_φ lr 1e-3: as for the MuJoCo presets (envs/mujoco.py says why)
    "sac": {"hidden": 256, "lr": 3e-4, "batch_size": 256, "learn_alpha": True},
    # log q floored at −5: once q_φ is sure of π_μ's skills (accuracy 1.00 by 580k env steps),
    # unfloored log q of π_θ's misses drove π_θ's critic loss from 2 to 1.3e3 (runs/fetch_s4)
    "disc": {"hidden": 256, "lr": 1e-3, "log_q_floor": -5.0},
    "encoder": {"z_dim": 3},
}


class Fetch(GoalEnv):
    """Fetch arm (Gymnasium-Robotics MJCF on MJX); action = gripper displacement via the mocap;
    view = the grip site's (x, y, z)."""

    name = "fetch"
    render_modes = ("image", "state")
    default_render = "image"
    view_low = VIEW_LOW
    view_high = VIEW_HIGH
    preset = PRESET

    def __init__(self, episode_length: int = 100, n_substeps: int = N_SUBSTEPS, timestep: float = TIMESTEP,
                 reset_noise: float = 0.0):
        """``reset_noise`` r > 0 (metres): s_0 is no longer FetchReach's constant state. ``reset``
        draws a target uniformly in p_0 ± r per axis and moves the gripper toward it for
        :data:`RESET_MOVES` env steps of the tracking action (as far as each step allows), so both
        policies start from the same random-start distribution. :meth:`default_state` stays the
        constant s_0 (for goals, such as the parametric curves, defined from p_0)."""
        import mujoco
        from mujoco import mjx

        if not (np.isfinite(reset_noise) and 0.0 <= reset_noise <= RESET_MOVES * ACTION_SCALE):
            raise ValueError(f"fetch reset_noise must be in [0, {RESET_MOVES * ACTION_SCALE:g}] m "
                             f"({RESET_MOVES} moves of {ACTION_SCALE} m), got {reset_noise}")
        self.reset_noise = float(reset_noise)
        self.episode_length = int(episode_length)
        self.n_substeps = int(n_substeps)
        m = build_model(timestep)
        self._mj_model = m
        self._gripper_body = int(m.body("robot0:gripper_link").id)
        self._grip_site = int(m.site("robot0:grip").id)
        self._dt = float(m.opt.timestep) * self.n_substeps
        # FetchReach's _env_setup: mocap 0.2 m above its default target, 10 env steps to settle
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        d.mocap_pos[0] = d.site_xpos[self._grip_site] + np.array([-0.498, 0.005, -0.431 + 0.2])
        d.mocap_quat[0] = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)
        for _ in range(10):
            mujoco.mj_step(m, d, nstep=self.n_substeps)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self.initial_grip = np.asarray(d.site_xpos[self._grip_site], np.float32).copy()
        with warnings.catch_warnings():  # "coplanar face" warnings about collision meshes (contacts are off)
            warnings.simplefilter("ignore", UserWarning)
            self._mx = mjx.put_model(m, impl="jax")
        self._d0 = fix_dtypes(mjx.put_data(m, d, impl="jax"))
        low, high = np.asarray(self.view_low), np.asarray(self.view_high)
        self.distance_scale = float(np.linalg.norm(high - low))

    # -- brax Env -------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 3 + 2 * self._mj_model.nv  # grip xyz, arm qpos, arm qvel

    @property
    def action_size(self) -> int:
        return 3

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def backend(self) -> str:
        return "mjx"

    def _obs(self, d) -> jax.Array:
        return jnp.concatenate([d.site_xpos[self._grip_site], d.qpos, d.qvel]).astype(jnp.float32)

    def default_state(self) -> State:
        """FetchReach's constant initial state (the grip at :attr:`initial_grip`)."""
        d = self._d0
        zero = jnp.zeros((), jnp.float32)
        return fix_dtypes(State(pipeline_state=d, obs=self._obs(d), reward=zero, done=zero, metrics={}, info={}))

    def reset(self, rng: jax.Array) -> State:
        state = self.default_state()  # FetchReach's initial state is deterministic
        if not self.reset_noise:
            return state
        r = self.reset_noise
        target = jnp.asarray(self.initial_grip) + jax.random.uniform(rng, (3,), jnp.float32, -r, r)

        def move(_, s):
            return self.step(s, jnp.clip((target - self.goal_view(s)) / ACTION_SCALE, -1.0, 1.0))

        return fix_dtypes(jax.lax.fori_loop(0, RESET_MOVES, move, state))

    def step(self, state: State, action: jax.Array) -> State:
        from mujoco import mjx

        action = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        d = state.pipeline_state
        target = d.xpos[self._gripper_body] + ACTION_SCALE * action  # FetchReach's mocap_set_action
        d = d.replace(mocap_pos=target[None].astype(d.mocap_pos.dtype))
        with _fusion_barriers():
            d = jax.lax.fori_loop(0, self.n_substeps, lambda _, x: mjx.step(self._mx, x), d)
            # mjx.step leaves xpos / site_xpos at the last substep's *start*: bring them to the
            # final qpos, so the view (and the next mocap target) is the state's own
            d = mjx.kinematics(self._mx, d)
        d = fix_dtypes(d)
        return state.replace(pipeline_state=d, obs=self._obs(d), reward=jnp.zeros_like(state.reward),
                             done=jnp.zeros_like(state.done))

    # -- goal contract --------------------------------------------------------------------
    def goal_view(self, state: State) -> jax.Array:
        return state.pipeline_state.site_xpos[self._grip_site].astype(jnp.float32)

    def render_goal(self, view: jax.Array, mode: str = "image") -> jax.Array:
        if mode == "image":
            return projection_image(view, self.view_low, self.view_high)
        if mode == "state":
            return jnp.asarray(view, jnp.float32)
        raise ValueError(f"{self.name} has no goal render {mode!r}")

    def goal_spec(self, mode: str) -> GoalSpec:
        self.check_render_mode(mode)
        if mode == "image":
            return GoalSpec(shape=(IMAGE_SIZE, IMAGE_SIZE, 3), kind="image")
        return GoalSpec(shape=(3,), kind="vector", low=tuple(self.view_low), high=tuple(self.view_high))

    def pixels_of(self, view):
        """``[3, 2]``: (row, col) of the blob's centre pixel in each channel of the image render."""
        return projection_pixels(view, self.view_low, self.view_high)
