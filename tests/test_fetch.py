"""fetch (Fetch arm on MJX): contract, jit/vmap/dtypes/no retrace, goal view, image render, curves.

The step compiles with ``xla_backend_optimization_level=0`` (faster to compile, slower to run,
which a handful of steps does not notice), as tests/test_mujoco.py does.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.fetch import Fetch
from gpim_jax.config import preset

FAST_COMPILE = {"xla_backend_optimization_level": 0}
FIXED = {jnp.dtype(d) for d in ("float32", "int32", "uint32", "bool")}


@pytest.fixture(scope="module")
def env():
    return Fetch()


def _check_finite_fixed(state):
    bad = []
    for path, leaf in jax.tree_util.tree_leaves_with_path(state):
        a = np.asarray(leaf)
        if jnp.dtype(leaf.dtype) not in FIXED or getattr(leaf, "weak_type", False):
            bad.append((jax.tree_util.keystr(path), str(leaf.dtype), "dtype"))
        elif a.dtype.kind == "f" and not np.isfinite(a).all():
            bad.append((jax.tree_util.keystr(path), str(leaf.dtype), "not finite"))
    assert not bad, bad


def _signature(tree):
    return jax.tree_util.tree_map(lambda x: (x.shape, x.dtype, getattr(x, "weak_type", False)), tree)


def test_contract_and_registry(env):
    from envs import env_class

    assert env_class("fetch") is Fetch
    assert env.episode_length == 100 and env.action_size == 3 and env.view_size == 3
    assert env.render_modes == ("image", "state") and env.default_render == "image"
    assert env.goal_spec("image").shape == (50, 50, 3) and env.goal_spec("state").shape == (3,)
    low, high = np.asarray(env.view_low), np.asarray(env.view_high)
    np.testing.assert_allclose(env.distance_scale, np.linalg.norm(high - low), rtol=1e-6)
    assert np.all(env.initial_grip > low) and np.all(env.initial_grip < high)
    # FetchReach's start: the gripper above the table's near edge
    np.testing.assert_allclose(env.initial_grip, [1.342, 0.749, 0.573], atol=0.02)
    cfg = preset("fetch")
    assert cfg.goal_mode == "trajectory" and cfg.sac.hidden == 256
    # the setting that follows the parametric curves (session 35)
    assert (cfg.num_skills, cfg.theta_mu_share, cfg.theta_hindsight, cfg.mu_speed_min) == (64, 0.25, 0.25, 0.1)


def test_jit_vmap_dtypes_no_retrace_view_and_direction(env):
    import mujoco

    n, steps = 3, 4
    traces = []

    def step(s, a):
        traces.append(1)  # runs only while tracing
        return jax.vmap(env.step)(s, a)

    reset = jax.jit(jax.vmap(env.reset), compiler_options=FAST_COMPILE)
    step_j = jax.jit(step, compiler_options=FAST_COMPILE)
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), n))
    action = jnp.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])  # +x, +y, -z
    states = [s0]
    for _ in range(steps):
        states.append(step_j(states[-1], action))
    jax.block_until_ready(states[-1])
    assert len(traces) == 1 and step_j._cache_size() == 1
    assert _signature(states[0]) == _signature(states[-1])
    for s in (states[0], states[-1]):
        _check_finite_fixed(s)
        assert s.obs.shape == (n, env.observation_size) and np.all(np.asarray(s.done) == 0)
    site = env._mj_model.site("robot0:grip").id
    for s in states:
        v = np.asarray(jax.vmap(env.goal_view)(s))
        np.testing.assert_array_equal(v, np.asarray(s.pipeline_state.site_xpos[:, site]))
    # and the same point from MuJoCo's C engine for the final joint angles
    m = env._mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(states[-1].pipeline_state.qpos[0])
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site_xpos[site], np.asarray(jax.vmap(env.goal_view)(states[-1]))[0], atol=1e-4)
    # a constant action moves the gripper in the commanded direction
    disp = np.asarray(jax.vmap(env.goal_view)(states[-1])) - np.asarray(jax.vmap(env.goal_view)(s0))
    want = np.asarray(action)
    for i in range(n):
        axis = int(np.argmax(np.abs(want[i])))
        assert disp[i, axis] * want[i, axis] > 0.05  # ≥ 5 cm in 4 steps (the mocap leads by 5 cm a step)
        assert np.abs(disp[i, axis]) > 3 * np.abs(np.delete(disp[i], axis)).max()


def test_image_render_peaks_and_determinism(env):
    low, high = np.asarray(env.view_low), np.asarray(env.view_high)
    # a hand-computed point: the centre of pixel column 10 in x, 40 in y, 25 in z
    # (u = 10.5, 40.5, 25.5 px of 50) -> channel 0 (x, y): row floor(50 - 40.5) = 9, col 10;
    # channel 1 (x, z): row 24, col 10; channel 2 (y, z): row 24, col 40
    u = np.array([10.5, 40.5, 25.5]) / 50
    p = jnp.asarray(low + (high - low) * u, jnp.float32)
    render = jax.jit(lambda v: env.render_goal(v, "image"))
    img = np.asarray(render(p))
    assert img.shape == (50, 50, 3) and img.dtype == np.float32
    np.testing.assert_array_equal(img, np.asarray(render(p)))  # deterministic
    assert img.min() >= 0.0 and img.max() <= 1.0
    want = [(9, 10), (24, 10), (24, 40)]
    for c in range(3):
        assert np.unravel_index(np.argmax(img[..., c]), (50, 50)) == want[c]
        np.testing.assert_allclose(img[want[c] + (c,)], 1.0, atol=1e-5)  # the peak sits on a pixel centre
    np.testing.assert_array_equal(env.pixels_of(p), np.asarray(want))
    # the grip's start and a vmapped batch agree with pixels_of
    views = jnp.asarray(low + (high - low) * np.random.default_rng(0).uniform(0.05, 0.95, (8, 3)), jnp.float32)
    imgs = np.asarray(jax.vmap(lambda v: env.render_goal(v, "image"))(views))
    for k in range(8):
        for c in range(3):
            assert np.unravel_index(np.argmax(imgs[k, ..., c]), (50, 50)) == tuple(env.pixels_of(views[k])[c])
    np.testing.assert_array_equal(np.asarray(env.render_goal(p, "state")), np.asarray(p))


@pytest.mark.parametrize("scale", ["workspace", "skill"])
def test_curve_files_inside_the_view_box(env, tmp_path, scale):
    from experiments import fetch_curves

    fetch_curves.main(["--out", str(tmp_path), "--reach", scale])
    reach = fetch_curves.SCALES[scale][0]
    low, high = np.asarray(env.view_low), np.asarray(env.view_high)
    for name in ("spiral", "helix"):
        g = np.load(tmp_path / f"{name}.npy")
        assert g.shape == (1, 100, 3) and g.dtype == np.float32
        assert np.all(g >= low) and np.all(g <= high)
        env.validate_goal_views(g, trajectory=True)
        np.testing.assert_allclose(g[0, 0], env.initial_grip, atol=1e-6)  # starts at the gripper
        assert np.all(np.abs(g[0] - env.initial_grip) <= reach + 1e-6)
        assert np.all(g[0] >= fetch_curves.REACHABLE_LOW - 1e-6) and np.all(g[0] <= fetch_curves.REACHABLE_HIGH + 1e-6)
    # the helix is the raw curve scaled by one isotropic factor
    raw = fetch_curves.raw_curves()["helix"]
    g = np.load(tmp_path / "helix.npy")[0]
    s = (g[-1, 0] - g[0, 0]) / (raw[-1, 0] - raw[0, 0])
    np.testing.assert_allclose(g - g[0], s * (raw - raw[0]), atol=1e-5)
    # the largest such factor: one axis touches its bound (the reach, or the reachable box's edge)
    room_up = np.minimum(reach, fetch_curves.REACHABLE_HIGH - env.initial_grip)
    room_down = np.minimum(reach, env.initial_grip - fetch_curves.REACHABLE_LOW)
    rel = g - g[0]
    used = np.max(np.maximum(rel.max(0) / room_up, -rel.min(0) / room_down))
    np.testing.assert_allclose(used, 1.0, atol=1e-4)


def test_skill_scale_curves_are_larger_than_workspace_ones(env):
    from experiments import fetch_curves

    small = fetch_curves.goal_curves(env.initial_grip, "workspace")
    big = fetch_curves.goal_curves(env.initial_grip, "skill")
    for name in ("spiral", "helix"):
        assert big[name][1] > small[name][1]
        np.testing.assert_allclose(big[name][0][0, 0], small[name][0][0, 0])  # same start
    with pytest.raises(ValueError, match="unknown curve scale"):
        fetch_curves.goal_curves(env.initial_grip, "huge")


def test_reset_noise_starts_where_drawn(env):
    """``reset_noise`` r: s_0 is the constant start moved toward p_0 + U(−r, r)^3 (drawn from the
    reset key); ``default_state`` stays the constant start; bad r fails before any model load."""
    import copy

    from envs.fetch import RESET_MOVES, ACTION_SCALE

    for bad in (-0.1, float("nan"), RESET_MOVES * ACTION_SCALE + 0.01):
        with pytest.raises(ValueError, match="reset_noise must be in"):
            Fetch(reset_noise=bad)
    noisy = copy.copy(env)  # the same model, no reload
    noisy.reset_noise = r = 0.15
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    s = jax.jit(jax.vmap(noisy.reset), compiler_options=FAST_COMPILE)(keys)
    _check_finite_fixed(s)
    v = np.asarray(jax.vmap(noisy.goal_view)(s))
    drawn = env.initial_grip + np.stack([np.asarray(jax.random.uniform(k, (3,), jnp.float32, -r, r)) for k in keys])
    np.testing.assert_allclose(v, drawn, atol=5e-3)  # measured: within 1.3 mm
    assert np.all(np.abs(v - env.initial_grip) <= r + 5e-3)
    assert min(np.linalg.norm(v[i] - v[j]) for i in range(3) for j in range(i)) > 0.02  # the keys differ
    np.testing.assert_array_equal(np.asarray(noisy.goal_view(noisy.default_state())), env.initial_grip)
    np.testing.assert_array_equal(np.asarray(env.goal_view(env.reset(keys[0]))), env.initial_grip)  # r = 0: constant
