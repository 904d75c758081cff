"""Lockstep rollouts (trajectory goals): π_θ one env step behind π_μ in one scan gives exactly the
sequential Step I → render → Step II rollouts, and the train step uses it where it is exact."""

import jax
import numpy as np
import pytest

from envs import make_env
from gpim_jax.config import ConfigError
from gpim_jax.rollout import reset_batch, rollout
from gpim_jax.train_step import GPIM, init_state, make_train_step
from tests.conftest import tiny_config


def test_lockstep_equals_sequential_rollouts():
    cfg = tiny_config(goal_mode="trajectory", goal_render="image")  # π_θ renders its goal each step
    gpim = GPIM(cfg, make_env("nav2d"))
    assert gpim.lockstep
    state = init_state(cfg, gpim.env)
    # non-trivial policies: perturb the freshly initialised actors
    noisy = lambda p, s: jax.tree_util.tree_map(  # noqa: E731
        lambda x: x + 0.3 * jax.random.normal(jax.random.PRNGKey(s), x.shape), p)
    mu_p, th_p = noisy(state.mu.params, 1), noisy(state.theta.params, 2)
    skill = jax.numpy.arange(4) % cfg.num_skills
    s_mu = reset_batch(gpim.env, jax.random.PRNGKey(3), 4)
    s_th = reset_batch(gpim.env, jax.random.PRNGKey(4), 4)

    @jax.jit
    def both(mu_p, th_p):
        key = jax.random.PRNGKey(5)
        _, mu_seq = rollout(gpim.env, s_mu, gpim.mu_policy(mu_p, skill, True), key, gpim.T)
        views = gpim.goal_views_from(mu_seq)
        _, th_seq = rollout(gpim.env, s_th, gpim.theta_policy(th_p, views, True), key, gpim.T)
        lock = gpim.rollout_lockstep(mu_p, skill, th_p, key, deterministic=True, s0=(s_mu, s_th))
        return mu_seq, th_seq, views, lock

    mu_seq, th_seq, views, (mu_lock, th_lock, views_lock) = both(mu_p, th_p)
    assert np.ptp(np.asarray(views), axis=0).max() > 0.1  # π_μ really moves: the goals change over time
    np.testing.assert_allclose(np.asarray(views_lock), np.asarray(views), atol=1e-5)
    for seq, lock in ((mu_seq, mu_lock), (th_seq, th_lock)):
        for a, b in zip(jax.tree_util.tree_leaves(seq), jax.tree_util.tree_leaves(lock)):
            assert a.shape == b.shape
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), atol=1e-5)
    # π_θ starts where it was put, and its first step follows g_0 = Render(s_1)
    np.testing.assert_allclose(np.asarray(th_lock.obs[0]), np.asarray(s_th.obs), atol=1e-6)
    # its own s_0, s̃_0 ~ p_0 (one reset over both batches) are the two reset_batch calls' states
    key = jax.random.PRNGKey(6)
    k_mu, k_theta, _ = jax.random.split(key, 3)
    s0 = (reset_batch(gpim.env, k_mu, 4), reset_batch(gpim.env, k_theta, 4))
    own = jax.jit(lambda: gpim.rollout_lockstep(mu_p, skill, th_p, key, deterministic=True))()
    given = jax.jit(lambda: gpim.rollout_lockstep(mu_p, skill, th_p, key, deterministic=True, s0=s0))()
    for a, b in zip(jax.tree_util.tree_leaves(own), jax.tree_util.tree_leaves(given)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)  # same keys; batch 8 vs 4


def test_train_step_picks_lockstep_only_where_exact():
    nav = make_env("nav2d")
    assert GPIM(tiny_config(goal_mode="trajectory", goal_render="state"), nav).lockstep
    assert not GPIM(tiny_config(goal_mode="trajectory", goal_render="state", lockstep_rollouts="off"), nav).lockstep
    assert not GPIM(tiny_config(goal_render="state"), nav).lockstep  # final goals: Render(s_T) comes last
    with pytest.raises(ConfigError, match="needs goal_mode trajectory"):
        tiny_config(lockstep_rollouts="on")
    with pytest.raises(ConfigError, match="lockstep_rollouts must be"):
        tiny_config(lockstep_rollouts="yes")
    with pytest.raises(ConfigError, match="lockstep_layout must be nested or flat"):
        tiny_config(lockstep_layout="interleaved")


def test_lockstep_train_step_stores_mu_views_as_theta_goals():
    """One lockstep train step: both buffers get B·T transitions, θ's stored goals are π_μ's next views."""
    cfg = tiny_config(goal_mode="trajectory", goal_render="state", lockstep_rollouts="on", updates_per_step=1)
    env = make_env("nav2d")
    state, m = jax.jit(make_train_step(cfg, env))(init_state(cfg, env))
    n = cfg.num_envs * env.episode_length
    assert int(state.mu_buffer.size) == n == int(state.theta_buffer.size)
    mu, th = state.mu_buffer.data, state.theta_buffer.data
    # the goal π_θ stored at (t, env) is the view π_μ reached at its step t in that env
    np.testing.assert_allclose(np.asarray(th["goal_view"][:n]), np.asarray(mu["next_view"][:n]), atol=1e-6)
    assert np.isfinite(float(m["delta_r"]))
