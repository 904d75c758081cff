"""config.skill_switch: π_μ's episodes change skill once, at a random step, so the goals π_θ
follows turn where its state cannot tell; every step is stored, rewarded and acted on at its own
skill ω_t."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.conftest import tiny_config
from envs import make_env
from gpim_jax.config import ConfigError
from gpim_jax.train_step import GPIM, init_state, make_train_step


def _cfg(**kw):
    base = dict(env="nav2d", goal_render="state", goal_mode="trajectory", skill_switch=1.0,
                num_envs=16, updates_per_step=0)
    base.update(kw)
    return tiny_config(**base)


def _by_step(buf, T, B):
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[: T * B].reshape((T, B) + x.shape[1:]), buf.data)


def test_episodes_switch_once_and_every_step_carries_its_skill():
    env = make_env("nav2d")
    cfg = _cfg()
    gpim = GPIM(cfg, env)
    T, B = gpim.T, cfg.num_envs
    state, m = jax.jit(make_train_step(cfg, env))(init_state(cfg, env))
    mu, th = _by_step(state.mu_buffer, T, B), _by_step(state.theta_buffer, T, B)
    changes = (np.diff(mu["skill"], axis=0) != 0).sum(0)
    assert changes.max() == 1  # at most one switch per episode
    assert (changes == 1).mean() >= 0.5  # skill_switch 1: all switch (ω' = ω with prob. 1/K)
    # π_θ's step t is scored at the skill π_μ had at step t (the one g_t came from)
    np.testing.assert_array_equal(th["skill"], mu["skill"])
    # the rollout reward of the metrics is the per-step one, as the replay reward recomputes it
    r = gpim.disc.reward(state.disc.params, gpim.disc_view(jnp.asarray(mu["next_view"])), jnp.asarray(mu["skill"]))
    np.testing.assert_allclose(float(m["mu/rollout_reward"]), float(r.mean()), rtol=1e-5)

    # schedule: ω up to τ − 1, ω' from τ on; τ uniform in 1..T−1, so both phases occur
    sched = np.asarray(gpim.switch_skills(jnp.arange(B) % 4, jax.random.PRNGKey(3)))
    assert sched.shape == (T, B)
    np.testing.assert_array_equal(sched[0], np.arange(B) % 4)
    # π_μ acts at step t on ω_t: the schedule's policy equals the one-skill policy of ω_t
    pi = gpim.mu_policy(state.mu.params, jnp.asarray(sched), deterministic=True)
    obs = jnp.asarray(mu["obs"][5])
    for t in (0, T // 2, T - 1):
        one = gpim.mu_policy(state.mu.params, jnp.asarray(sched[t]), deterministic=True)
        np.testing.assert_allclose(np.asarray(pi(obs, t, jax.random.PRNGKey(0))),
                                   np.asarray(one(obs, t, jax.random.PRNGKey(0))), atol=1e-6)
    # no switch at 0: one skill per episode, as before
    none = GPIM(_cfg(skill_switch=0.0, num_envs=4), env)
    s0, _ = jax.jit(make_train_step(none.config, env))(init_state(none.config, env))
    assert (np.diff(_by_step(s0.mu_buffer, T, 4)["skill"], axis=0) == 0).all()


@pytest.mark.parametrize("kw, msg", [
    (dict(skill_switch=1.5), r"skill_switch must be in \[0, 1\]"),
    (dict(skill_switch=float("nan")), r"skill_switch must be in \[0, 1\]"),
    (dict(goal_mode="final"), "skill_switch needs goal_mode trajectory"),
])
def test_bad_skill_switch_is_refused(kw, msg):
    with pytest.raises(ConfigError, match=msg):
        _cfg(**kw)


def test_mu_speed_scales_the_stepped_and_stored_actions():
    """config.mu_speed_min: π_μ's training episodes step (and store) c·π_μ(a|s, ω), c ~ U[min, 1]
    per env; c = 1 is the unscaled policy."""
    env = make_env("nav2d")
    cfg = _cfg(skill_switch=0.0, mu_speed_min=0.2)
    gpim = GPIM(cfg, env)
    T, B = gpim.T, cfg.num_envs
    state, _ = jax.jit(make_train_step(cfg, env))(init_state(cfg, env))
    mu = _by_step(state.mu_buffer, T, B)
    # a rollout at speeds c steps and records c times the policy's action, env by env
    speed = jnp.asarray([0.2, 0.5, 1.0, 1.0])
    skill = jnp.arange(4)
    key = jax.random.PRNGKey(2)
    slow = gpim.rollout_mu(state.mu.params, skill, key, deterministic=True, speed=speed)
    one = gpim.mu_policy(state.mu.params, skill, deterministic=True)
    a = np.asarray(one(slow.obs[3], 3, key))
    np.testing.assert_allclose(np.asarray(slow.action[3]), a * np.asarray(speed)[:, None], atol=1e-6)
    full = gpim.rollout_mu(state.mu.params, skill, key, deterministic=True)
    np.testing.assert_allclose(np.asarray(full.action[0])[2:], np.asarray(slow.action[0])[2:], atol=1e-6)
    # in training the episodes' largest |action| differ per env (one c each) and stay in range
    mag = np.abs(mu["action"]).max(axis=(0, 2))
    assert mag.max() <= 1.0 + 1e-6 and mag.std() > 0
    with pytest.raises(ConfigError, match=r"mu_speed_min must be in \(0, 1\]"):
        _cfg(mu_speed_min=0.0)
    with pytest.raises(ConfigError, match="mu_speed_min scales continuous actions"):
        GPIM(tiny_config(env="grid7", mu_speed_min=0.5), make_env("grid7"))
