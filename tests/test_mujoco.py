"""brax MuJoCo goal envs (halfcheetah, swimmer): env contract, renders, metric II, one GPIM step.

brax's physics takes ~25 s per XLA compile of a vmapped step at the default optimisation level on
this CPU; the tests compile with ``xla_backend_optimization_level=0`` (~3× faster to compile,
slower to run, which a handful of steps does not notice).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import env_class, make_env
from envs.mujoco import HalfCheetah, Swimmer
from gpim_jax.config import preset
from gpim_jax.evaluate import trajectory_distance
from gpim_jax.rollout import Trajectory
from gpim_jax.train_step import GPIM, make_train_step
from tests.conftest import tiny_config

FAST_COMPILE = {"xla_backend_optimization_level": 0}
FIXED = {jnp.dtype(d) for d in ("float32", "int32", "uint32", "bool")}


def jit(f, **kw):
    return jax.jit(f, compiler_options=FAST_COMPILE, **kw)


@pytest.fixture(scope="module")
def cheetah():
    return make_env("halfcheetah")


@pytest.fixture(scope="module")
def swimmer():
    return make_env("swimmer")


def _signature(tree):
    return jax.tree_util.tree_map(lambda x: (x.shape, x.dtype, getattr(x, "weak_type", False)), tree)


def _check_finite_fixed(state):
    bad = []
    for path, leaf in jax.tree_util.tree_leaves_with_path(state):
        a = np.asarray(leaf)
        if jnp.dtype(leaf.dtype) not in FIXED or getattr(leaf, "weak_type", False):
            bad.append((jax.tree_util.keystr(path), str(leaf.dtype), "dtype"))
        elif a.dtype.kind == "f" and not np.isfinite(a).all():
            bad.append((jax.tree_util.keystr(path), str(leaf.dtype), "not finite"))
    assert not bad, bad


def _run_env(env, n=3, steps=6):
    """Jitted, vmapped reset and step (counting traces); a constant action so the body moves."""
    traces = []

    def step(s, a):
        traces.append(1)  # runs only while tracing
        return jax.vmap(env.step)(s, a)

    reset = jit(jax.vmap(env.reset))
    step_j = jit(step)
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), n))
    action = jnp.tile(jnp.linspace(-1.0, 1.0, env.action_size)[None], (n, 1))
    states = [s0]
    for _ in range(steps):
        states.append(step_j(states[-1], action))
    jax.block_until_ready(states[-1])
    return states, traces, step_j


def test_registry_and_contract(cheetah, swimmer):
    assert env_class("halfcheetah") is HalfCheetah and env_class("swimmer") is Swimmer
    assert isinstance(cheetah, HalfCheetah) and isinstance(swimmer, Swimmer)
    for env in (cheetah, swimmer):
        assert env.episode_length == 50  # Table 2 path length
        assert env.backend == "generalized"  # CPU: "auto" picks generalized
        assert env.view_size == 2 and env.render_modes == ("image", "state") and env.default_render == "image"
        assert env.goal_spec("image").shape == (50, 50, 3) and env.goal_spec("image").kind == "image"
        assert env.goal_spec("state").shape == (2,)
        low, high = np.asarray(env.view_low), np.asarray(env.view_high)
        np.testing.assert_allclose(env.distance_scale, np.linalg.norm(high - low), rtol=1e-6)
        assert env.preset["goal_mode"] == "trajectory" and env.preset["sac"]["hidden"] == 256
        assert preset(env.name).goal_mode == "trajectory"  # a valid GPIMConfig
        v = np.asarray(env.sample_goal_views(jax.random.PRNGKey(0), 100))
        assert v.shape == (100, 2) and np.all(v >= low) and np.all(v <= high)
    assert cheetah.observation_size == 18 and cheetah.action_size == 6  # x position included
    assert swimmer.observation_size == 10 and swimmer.action_size == 2
    with pytest.raises(ValueError, match="backends"):
        Swimmer(backend="mjx")  # brax has no mjx swimmer (fails before building anything)


def test_halfcheetah_jit_vmap_dtypes_no_retrace_and_torso_view(cheetah):
    states, traces, step_j = _run_env(cheetah)
    assert len(traces) == 1 and step_j._cache_size() == 1  # the second and later steps reuse the trace
    assert _signature(states[0]) == _signature(states[-1])
    for s in (states[0], states[-1]):
        _check_finite_fixed(s)
        assert s.obs.shape == (3, cheetah.observation_size) and np.all(np.asarray(s.done) == 0)
    views = [np.asarray(jax.vmap(cheetah.goal_view)(s)) for s in states]
    for s, v in zip(states, views):
        q = np.asarray(s.pipeline_state.q)
        np.testing.assert_allclose(v, np.stack([q[:, 0], 0.7 + q[:, 1]], -1), atol=1e-6)  # torso x, z from q
        torso = np.asarray(s.pipeline_state.x.pos[:, 0])  # [B, xyz], the kinematics' torso position
        np.testing.assert_allclose(v, torso[:, [0, 2]], atol=0.02)  # (mjx: x lags q by one physics substep)
    assert np.all(np.abs(views[-1] - views[0]).max(-1) > 1e-3)  # the torso moved
    assert views[0][:, 1].min() > 0.4  # starts standing (torso z ≈ 0.6)


def test_mjx_template_reset_matches_brax_reset_and_its_next_state():
    """The mjx backend's reset skips mjx.forward (a host-made template holds s_0's derived fields):
    the same pytree as brax's reset, q and q̇ from brax's own reset code, obs and view from them,
    and one step later the state MuJoCo's C engine reaches from the same q, q̇. (brax's exact reset
    is traced, not compiled: its mjx.forward costs a compile as long as the step's.)"""
    import mujoco

    fast, exact = make_env("halfcheetah", backend="mjx"), make_env("halfcheetah", backend="mjx", template_reset=False)
    assert fast.template_reset and not exact.template_reset
    assert not make_env("halfcheetah", backend="generalized").template_reset
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    s0, e0 = jit(jax.vmap(fast.reset))(keys), jax.eval_shape(jax.vmap(exact.reset), keys)
    assert jax.tree_util.tree_structure(s0) == jax.tree_util.tree_structure(e0)
    sig = lambda t: [(x.shape, x.dtype, x.weak_type) for x in jax.tree_util.tree_leaves(t)]  # noqa: E731
    assert sig(s0) == sig(e0)  # (mjx states hold numpy static fields: compare the leaves)
    m = fast._env.sys.mj_model
    q, qd = np.asarray(s0.pipeline_state.q), np.asarray(s0.pipeline_state.qd)
    init_q = np.asarray(fast._env.sys.init_q)
    assert 0 < np.abs(q - init_q).max() <= 0.1 + 1e-6 and np.all(q[0] != q[1])  # brax's noise, one per key
    np.testing.assert_array_equal(np.asarray(s0.obs), np.concatenate([q, qd], -1))  # x position included
    np.testing.assert_allclose(np.asarray(jax.vmap(fast.goal_view)(s0)), np.stack([q[:, 0], 0.7 + q[:, 1]], -1),
                               atol=1e-6)
    action = jnp.tile(jnp.linspace(-1.0, 1.0, fast.action_size)[None], (3, 1))
    s1 = jit(jax.vmap(fast.step))(s0, action)
    for i in range(3):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = q[i], qd[i]
        mujoco.mj_forward(m, d)  # brax's exact s_0: derived fields at the noisy q
        # s_0's derived fields are the template's (init_q's torso), not the noisy q's
        assert np.abs(np.asarray(s0.pipeline_state.x.pos[i]) - d.xpos[1:]).max() > 1e-4
        d.ctrl[:] = np.asarray(action[i])
        for _ in range(fast._env._n_frames):
            mujoco.mj_step(m, d)
        np.testing.assert_allclose(np.asarray(s1.obs[i]), np.concatenate([d.qpos, d.qvel]), atol=1e-4)
        np.testing.assert_allclose(np.asarray(s1.pipeline_state.x.pos[i]), d.xpos[1:], atol=1e-4)


def test_swimmer_steps_with_the_fluid_shim_and_tip_view(swimmer, monkeypatch):
    import brax.fluid

    from envs import _brax_compat

    n, steps = 3, 6
    action = jnp.tile(jnp.array([1.0, -1.0]), (n, 1))

    def run(keys):  # reset and scanned steps in one compile
        s0 = jax.vmap(swimmer.reset)(keys)

        def body(s, _):
            s = jax.vmap(swimmer.step)(s, action)
            return s, (jax.vmap(swimmer.goal_view)(s), s.pipeline_state.q[:, :2])

        s_end, (views, q) = jax.lax.scan(body, s0, None, length=steps)
        return s0, s_end, views, q

    s0, s_end, views, q = jit(run)(jax.random.split(jax.random.PRNGKey(0), n))
    for s in (s0, s_end):
        _check_finite_fixed(s)
    np.testing.assert_array_equal(np.asarray(views), np.asarray(q))  # the tip is q[0:2]
    np.testing.assert_array_equal(np.asarray(swimmer.goal_view(jax.tree_util.tree_map(lambda x: x[0], s0))),
                                  np.asarray(s0.pipeline_state.q[0, :2]))
    assert np.all(np.abs(np.asarray(views[-1]) - np.asarray(s0.pipeline_state.q[:, :2])).max(-1) > 1e-4)  # moved

    # the shim is what makes it work: with brax.fluid's own jnp, tracing a step fails on this jax
    assert isinstance(brax.fluid.jp, _brax_compat._JnpWithLegacyClip) == _brax_compat.clip_needs_shim()
    if _brax_compat.clip_needs_shim():
        monkeypatch.setattr(brax.fluid, "jp", jnp)
        with pytest.raises(TypeError):
            jax.eval_shape(swimmer.step, jax.tree_util.tree_map(lambda x: x[0], s0), jnp.zeros(2))


def test_image_render_peak_determinism_clipping_and_vmap(cheetah, swimmer):
    for env in (cheetah, swimmer):
        low, high = np.asarray(env.view_low), np.asarray(env.view_high)
        # a known trajectory: a straight line across the box's interior
        traj = jnp.asarray(low + (high - low) * np.linspace(0.113, 0.887, 50)[:, None], jnp.float32)
        render = jit(jax.vmap(lambda v: env.render_goal(v, "image")))
        imgs = np.asarray(render(traj))
        assert imgs.shape == (50, 50, 50, 3) and imgs.dtype == np.float32
        np.testing.assert_array_equal(imgs, np.asarray(render(traj)))  # deterministic
        assert imgs.min() >= 0.0 and imgs.max() <= 1.0
        for t in (0, 17, 49):
            red_drop = 1.0 - imgs[t, :, :, 1]  # the blob darkens green most
            peak = np.unravel_index(np.argmax(red_drop), red_drop.shape)
            assert peak == tuple(int(i) for i in env.pixel_of(traj[t]))
        np.testing.assert_array_equal(np.asarray(env.render_goal(traj[3], "state")), np.asarray(traj[3]))

    # a hand-computed case: halfcheetah torso at x = 5 (middle of [-5, 15]), z = 0.75 (middle of
    # [-0.5, 2]) sits at the centre of the image: u = 25 px on both axes -> col floor(25) = 25,
    # row floor(50 - 25) = 25 (rows count downwards).
    assert tuple(int(i) for i in cheetah.pixel_of(jnp.array([5.0, 0.75]))) == (25, 25)
    # x = -5 + 20 * 10.5 / 50 = -0.8, z = -0.5 + 2.5 * 40.5 / 50 = 1.525: centre of pixel (row 9, col 10)
    img = np.asarray(cheetah.render_goal(jnp.array([-0.8, 1.525]), "image"))
    assert np.unravel_index(np.argmax(1.0 - img[..., 1]), (50, 50)) == (9, 10)
    np.testing.assert_allclose(img[9, 10], [0.9, 0.15, 0.15], atol=1e-5)  # the exact blob colour
    # outside the box: clipped to the border
    img = np.asarray(cheetah.render_goal(jnp.array([40.0, -3.0]), "image"))
    assert np.unravel_index(np.argmax(1.0 - img[..., 1]), (50, 50)) == (49, 49)


def test_metric_two_trajectory_average_by_hand(cheetah):
    """Metric II = (1/T) Σ_t ‖s̃_{t+1} − g_t‖ / scale, with the env's goal_distance."""
    T, B = 50, 2
    t = np.arange(T, dtype=np.float32)
    goals = np.stack([t * 0.2, 0.6 + 0.1 * np.sin(t)], -1)  # a running torso, [T, 2]
    goals = np.stack([goals, goals], 1)  # [T, B, 2]
    achieved = goals.copy()
    achieved[::2, 0] += np.array([3.0, 4.0])  # env 0: off by (3, 4) -> 5 on even steps, 0 on odd steps
    achieved[:, 1] += np.array([0.0, 1.0])  # env 1: off by 1 in z at every step
    scale = np.sqrt(20.0**2 + 2.5**2)
    assert cheetah.distance_scale == pytest.approx(scale, rel=1e-6)
    want = np.array([2.5, 1.0]) / scale
    cfg = tiny_config(env="halfcheetah", goal_mode="trajectory", goal_render="state")
    gpim = GPIM(cfg, cheetah)
    traj = Trajectory(obs=None, action=None, next_obs=None, next_view=jnp.asarray(achieved),
                      done=jnp.zeros((T, B)))
    np.testing.assert_allclose(np.asarray(gpim.goal_distance(traj, jnp.asarray(goals))), want, rtol=1e-5)
    # the same through evaluate's metric II ([N, T, d] layout)
    got = trajectory_distance(jnp.swapaxes(achieved, 0, 1), jnp.swapaxes(goals, 0, 1), cheetah.distance_scale)
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5)


def test_one_gpim_train_step_on_halfcheetah_trajectory_image_goals(cheetah):
    cfg = tiny_config(env="halfcheetah", goal_mode="trajectory", goal_render="image", num_envs=2,
                      updates_per_step=1)
    state = jit(GPIM(cfg, cheetah).init)(jax.random.PRNGKey(0))  # init_state, compiled faster
    step = jit(make_train_step(cfg, cheetah), donate_argnums=0)
    state, metrics = step(state)
    jax.block_until_ready(state)
    assert int(state.train_steps) == 1
    assert int(state.env_steps) == 2 * cfg.num_envs * 50
    assert int(state.theta_buffer.size) == cfg.num_envs * 50
    assert state.theta_buffer.data["goal_view"].shape[-1] == 2  # views stored, images rendered on sampling
    assert all(np.isfinite(float(v)) for v in metrics.values()), metrics
    assert 0.0 <= float(metrics["delta_r"]) < 1.0


def test_l2_baselines_drop_gpim_hindsight():
    """experiments.mujoco's L2 baselines keep GPIM's config (π_μ, q_φ, the time input) and stay
    plain L2: the GPU preset's hindsight relabelling is off for them, nothing else changes."""
    import dataclasses

    from experiments.mujoco import run_configs
    from gpim_jax.config import preset

    gpu = preset("halfcheetah", accelerator=True)
    runs = run_configs(gpu, l2=True, l2_state=True, l2_sigma=500.0)
    assert runs["gpim"] is gpu and gpu.theta_hindsight == 0.25
    for name, reward in (("l2", "l2"), ("l2_state", "l2_state")):
        c = runs[name]
        assert c.theta_reward == reward and c.theta_hindsight == 0.0
        same = dataclasses.replace(c, theta_reward=gpu.theta_reward, theta_hindsight=gpu.theta_hindsight,
                                   l2_sigma=gpu.l2_sigma)
        assert same == gpu  # nothing else differs
    assert runs["l2_state"].l2_sigma == 500.0 and runs["l2"].num_envs == gpu.num_envs
    assert set(run_configs(gpu)) == {"gpim"}
