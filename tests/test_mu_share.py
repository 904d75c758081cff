"""config.theta_mu_share: rows of π_θ's SAC batch taken from π_μ's replay, relabelled with the
goal of their own π_μ episode (g = Render(s_T), stored as ``final_view``; with trajectory goals
g_t = Render(s_{t+1}), the item's own next view, and g_{t+1}, stored as ``next_goal_view``)."""

import jax
import numpy as np
import pytest

from tests.conftest import tiny_config
from envs import make_env
from envs.colour_shape import ABSENT, BLUE_CIRCLE, NUM_COMBOS, combo_index
from gpim_jax.config import ConfigError
from gpim_jax.train_step import GPIM, init_state, make_train_call, make_train_step

T = 20  # colour_shape's episode length


@pytest.fixture(scope="module")
def env():
    return make_env("colour_shape")


def _cfg(**kw):
    base = dict(env="colour_shape", num_skills=4, num_envs=16, buffer_size=16 * T * 2)
    base.update(kw)
    return tiny_config(**base)


def test_default_off_keeps_the_buffer_layout(env):
    # (the default train step itself is tested in test_train_step.py)
    cfg = _cfg()
    assert cfg.theta_mu_share == 0.0
    gpim = GPIM(cfg, env)
    state = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))  # (the layout only: nothing to compile)
    assert set(state.mu_buffer.data) == set(gpim._step_item()) and "final_view" not in state.mu_buffer.data
    assert "final_view" not in state.theta_buffer.data


def test_mu_buffer_holds_each_episodes_final_view(env):
    cfg = _cfg(theta_mu_share=0.5, updates_per_step=0)
    gpim = GPIM(cfg, env)
    state = init_state(cfg, env)
    assert state.mu_buffer.data["final_view"].shape == (cfg.buffer_capacity(T), env.view_size)
    # from a rollout: every step of episode b carries that episode's last next_view
    skill = np.arange(16, dtype=np.int32) % 4

    @jax.jit
    def last_and_final(params, key):  # a rollout's last next_view, and its items' final_view
        traj = gpim.rollout_mu(params, skill, key)
        return traj.next_view[-1], gpim.mu_items(traj, skill)["final_view"]

    last, final = map(np.asarray, last_and_final(state.mu.params, jax.random.PRNGKey(0)))
    final = final.reshape(T, 16, -1)
    np.testing.assert_array_equal(final, np.broadcast_to(last, final.shape))
    # in the buffer after a train step (S = 1: slots 0..T·B−1, time-major)
    state, _ = jax.jit(make_train_step(cfg, env))(state)
    data = jax.tree_util.tree_map(lambda x: np.asarray(x)[: 16 * T].reshape((T, 16) + x.shape[1:]),
                                  state.mu_buffer.data)
    np.testing.assert_array_equal(data["final_view"], np.broadcast_to(data["next_view"][-1], data["final_view"].shape))
    assert not np.array_equal(data["final_view"], data["next_view"])  # the agents moved: a real check


def _batches(env, n_theta, final_views):
    """A hand-made π_θ batch (rows tagged by their obs) and π_μ items with the given final views
    (next_view and goal views that differ from them, so that a mix-up shows)."""
    o, a, d = env.observation_size, env.action_size, env.view_size
    n = final_views.shape[0]
    f32 = np.float32
    # (host arrays: the same values as jnp's, without a compile per op)
    theta_b = {"obs": np.arange(n_theta, dtype=f32)[:, None] * np.ones((1, o), f32),
               "skill": np.full((n_theta,), 3, np.int32), "action": np.zeros((n_theta, a), f32),
               "next_obs": np.zeros((n_theta, o), f32), "next_view": np.full((n_theta, d), 7.0, f32),
               "done": np.zeros((n_theta,), f32),
               "goal_view": _view_of_combo(env, np.full((n_theta,), combo_index("red", "square"), np.int32))}
    mu_b = {"obs": -1.0 - np.arange(n, dtype=f32)[:, None] * np.ones((1, o), f32),
            "skill": np.arange(n, dtype=np.int32) % 3, "action": np.ones((n, a), f32),
            "next_obs": np.ones((n, o), f32), "next_view": np.full((n, d), 9.0, f32),
            "done": np.ones((n,), f32), "final_view": final_views}
    return theta_b, mu_b


def _view_of_combo(env, combos):
    return np.asarray(jax.jit(env.view_of_combo)(combos))


def _final_views(env):
    """8 π_μ final views: valid goals, one blue circle (held out) and two at no object."""
    red_circle, blue_square = combo_index("red", "circle"), combo_index("blue", "square")
    views = _view_of_combo(env, np.array([red_circle, blue_square, BLUE_CIRCLE, red_circle,
                                          blue_square, red_circle, blue_square, red_circle], np.int32)).copy()
    views[3] = np.full((NUM_COMBOS,), 3.0)  # at no object: no goal
    views[6] = [ABSENT, 0.8, ABSENT, 2.0]  # nearest 0.8 > touch radius
    return views, np.array([True, True, False, False, True, True, False, True])


def test_mu_as_theta_relabels_allowed_rows_only(env):
    gpim = GPIM(_cfg(theta_mu_share=0.5, holdout_goals="blue_circle"), env)  # n = 8 of 16
    final, allowed = _final_views(env)
    theta_b, mu_b = _batches(env, 16, final)
    out, used = jax.jit(gpim.mu_as_theta)(theta_b, mu_b)
    np.testing.assert_array_equal(np.asarray(used), allowed)
    out = jax.tree_util.tree_map(np.asarray, out)
    assert set(out) == set(theta_b)  # π_θ's format: no final_view
    rows = np.flatnonzero(allowed)
    kept = np.setdiff1d(np.arange(16), rows)
    np.testing.assert_array_equal(out["goal_view"][rows], np.asarray(final)[rows])  # the episode's final view
    for k in ("obs", "skill", "action", "next_obs", "next_view", "done"):
        np.testing.assert_array_equal(out[k][rows], np.asarray(mu_b[k])[rows], err_msg=k)
        np.testing.assert_array_equal(out[k][kept], np.asarray(theta_b[k])[kept], err_msg=k)
    np.testing.assert_array_equal(out["goal_view"][kept], np.asarray(theta_b["goal_view"])[kept])
    # without the hold-out the blue circle (row 2) is used too
    gpim = GPIM(_cfg(theta_mu_share=0.5), env)
    _, used = jax.jit(gpim.mu_as_theta)(theta_b, mu_b)
    np.testing.assert_array_equal(np.asarray(used), allowed | (np.arange(8) == 2))


def test_mu_as_theta_with_two_buffer_blocks_replaces_each_blocks_head(env):
    cfg = _cfg(theta_mu_share=0.5, holdout_goals="blue_circle", data_shards=2, data_parallel="off")
    gpim = GPIM(cfg, env)
    assert gpim.num_shards == 2
    final, allowed = _final_views(env)
    theta_b, mu_b = _batches(env, 16, final)
    out, _ = jax.jit(gpim.mu_as_theta)(theta_b, mu_b)
    # block 0 (rows 0..7) takes μ items 0..3 at rows 0..3, block 1 (rows 8..15) items 4..7 at rows 8..11
    rows = np.concatenate([np.arange(4), 8 + np.arange(4)])
    want = theta_b["obs"][:, 0].copy()
    want[rows[allowed]] = mu_b["obs"][:, 0][allowed]
    np.testing.assert_array_equal(np.asarray(out["obs"][:, 0]), want)


@pytest.mark.parametrize("kw, match", [
    (dict(theta_mu_share=1.0), "theta_mu_share must be in"),
    (dict(theta_mu_share=-0.1), "theta_mu_share must be in"),
    (dict(theta_mu_share=0.5, theta_reward="l2_state"), "theta_reward l2_state needs goal_mode trajectory"),
    (dict(theta_mu_share=0.01), "rounds to 0 items"),  # of a batch of 16
    (dict(theta_mu_share=5 / 16, data_shards=2), "theta_mu_share .* not divisible by data_shards 2"),
])
def test_config_errors_name_the_field(kw, match):
    with pytest.raises(ConfigError, match=match):
        _cfg(**kw)


@pytest.mark.parametrize("kw", [dict(), dict(fuse_updates="off", overlap_rollouts=True, data_shards=2, data_parallel="off")],
                         ids=["fuse", "unfused_overlap_2shards"])
def test_train_call_with_mu_share_is_finite_and_uses_mu_items(env, kw):
    cfg = _cfg(theta_mu_share=0.5, holdout_goals="blue_circle", theta_reward="posterior", **kw)
    assert GPIM(cfg, env).fuse == (not kw)
    state = init_state(cfg, env)
    state, m = make_train_call(cfg, env)(state)  # 2 train steps of 2 updates
    assert all(np.isfinite(float(v)) for v in m.values()), m
    assert 0.0 < float(m["theta/mu_share_used"]) <= 0.5


def test_trajectory_goals_relabel_each_step_with_its_own_next_views():
    """Trajectory goals: π_μ's item of step t carries g_{t+1}'s view (s_{t+2}'s, the last one
    repeated); relabelled, its goal is its own next view, its next goal that one, and (for the
    l2_state baseline) its goal observation its own next_obs."""
    nav = make_env("nav2d")
    cfg = tiny_config(goal_render="state", goal_mode="trajectory", theta_mu_share=0.5, updates_per_step=0,
                      theta_reward="l2_state")
    gpim = GPIM(cfg, nav)
    state, _ = jax.jit(make_train_step(cfg, nav))(init_state(cfg, nav))
    Tn, B = gpim.T, cfg.num_envs
    data = jax.tree_util.tree_map(lambda x: np.asarray(x)[: B * Tn].reshape((Tn, B) + x.shape[1:]),
                                  state.mu_buffer.data)
    assert "final_view" not in data
    np.testing.assert_array_equal(data["next_goal_view"][:-1], data["next_view"][1:])
    np.testing.assert_array_equal(data["next_goal_view"][-1], data["next_view"][-1])
    assert not np.array_equal(data["next_goal_view"], data["next_view"])  # the agents moved: a real check
    # relabelled rows (the first n = 8 of 16): π_μ's transition, its own views as goals
    th = jax.tree_util.tree_map(lambda x: np.asarray(x)[:16], state.theta_buffer.data)
    mu = jax.tree_util.tree_map(lambda x: np.asarray(x)[40:48], state.mu_buffer.data)  # filled slots (80 of them)
    assert np.abs(mu["next_obs"]).sum() > 0
    out, used = jax.jit(gpim.mu_as_theta)(th, mu)
    out = jax.tree_util.tree_map(np.asarray, out)
    assert set(out) == set(th) and np.asarray(used).all()  # nav2d: every view is a goal
    np.testing.assert_array_equal(out["goal_view"][:8], mu["next_view"])
    np.testing.assert_array_equal(out["next_goal_view"][:8], mu["next_goal_view"])
    np.testing.assert_array_equal(out["goal_obs"][:8], mu["next_obs"])
    for k in ("obs", "skill", "action", "next_obs", "next_view", "done"):
        np.testing.assert_array_equal(out[k][:8], mu[k], err_msg=k)
        np.testing.assert_array_equal(out[k][8:], th[k][8:], err_msg=k)
    # so the baseline's reward on a relabelled row is its best, 0 (the row is on its goal)
    r = np.asarray(jax.jit(gpim.theta_batch)(state.disc.params, out).reward)
    np.testing.assert_array_equal(r[:8], 0.0)
    assert (r[8:] < 0).all()
