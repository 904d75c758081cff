"""Archery (envs/archery.py): geometry, the mirrored stochastic variant, renders, and one jitted
GPIM train step with T = 1."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from envs.archery import IMAGE_HEIGHT, IMAGE_WIDTH, Archery, ArcheryStochastic
from gpim_jax.config import preset
from gpim_jax.train_step import GPIM, init_state, make_train_step
from tests.conftest import tiny_config

# a = ±1 reaches the line's ends, a = 0 its centre; x = D tan(a · atan(L / 2D)), L = 10, D = 5
ACTIONS = np.array([-1.0, -0.5, 0.0, 0.25, 0.5, 1.0, 3.0], np.float32)
LANDINGS = np.array([-5.0, -5 * math.tan(math.pi / 8), 0.0, 5 * math.tan(math.pi / 16),
                     5 * math.tan(math.pi / 8), 5.0, 5.0], np.float32)  # 3.0 is clipped to 1


ENVS = {False: Archery(), True: Archery(stochastic=True)}


@functools.lru_cache(maxsize=None)
def _shooter(stochastic):
    env = ENVS[stochastic]

    @jax.jit
    def run(keys, actions):
        s0 = jax.vmap(env.reset)(keys)
        return s0, jax.vmap(env.step)(s0, actions)

    return run


def _shoot(env, actions, seed=0, n=4000):
    """Reset ``n`` envs from ``seed``'s keys and shoot ``actions`` (tiled to ``n``); one jit per env."""
    actions = np.resize(np.asarray(actions, np.float32), n)
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    return _shooter(env.stochastic)(keys, jnp.asarray(actions)[:, None])


def test_registry_and_preset():
    env = make_env("archery")
    assert isinstance(env, Archery) and not env.stochastic and env.episode_length == 1
    assert Archery(stochastic=True).stochastic and ArcheryStochastic().stochastic
    assert ArcheryStochastic.preset == Archery.preset
    cfg = preset("archery")
    assert cfg.env == "archery" and 8 <= cfg.num_skills <= 16 and cfg.num_envs == 64
    assert env.view_low == (-5.0,) and env.view_high == (5.0,) and env.distance_scale == 10.0


def test_deterministic_lands_at_known_positions():
    env = ENVS[False]
    s0, s1 = _shoot(env, ACTIONS)
    want = np.resize(LANDINGS, 4000)
    np.testing.assert_allclose(np.asarray(env.goal_view(s1))[:, 0], want, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s1.obs)[:, 0], want / 5.0, atol=1e-5)
    assert np.all(np.asarray(s1.done) == 1.0) and np.all(np.asarray(s0.done) == 0.0)  # one-shot episodes
    assert not np.any(np.asarray(s1.info["mirrored"]))
    # same landing for any reset key: nothing random in the deterministic env
    _, s1b = _shoot(env, ACTIONS, seed=123)
    np.testing.assert_array_equal(np.asarray(s1b.pipeline_state), np.asarray(s1.pipeline_state))
    # action_for inverts the geometry
    np.testing.assert_allclose(np.asarray(env.action_for(jnp.asarray(LANDINGS[:6]))), ACTIONS[:6], atol=1e-5)


def test_reset_and_step_keep_fixed_dtypes_and_scan():
    env = Archery(stochastic=True)
    s0 = env.reset(jax.random.PRNGKey(0))
    assert s0.info["rng"].dtype == jnp.uint32 and s0.info["mirrored"].dtype == jnp.bool_
    s1 = env.step(s0, jnp.array([0.3]))
    t0 = jax.tree_util.tree_map(lambda x: (x.shape, x.dtype, getattr(x, "weak_type", False)), s0)
    t1 = jax.tree_util.tree_map(lambda x: (x.shape, x.dtype, getattr(x, "weak_type", False)), s1)
    assert t0 == t1
    # usable as a scan carry (the rollout's): each step draws a fresh coin
    def body(s, _):
        s = env.step(s, jnp.array([0.3]))
        return s, s.info["mirrored"]

    _, mirrored = jax.lax.scan(body, s0, None, length=64)
    m = np.asarray(mirrored)
    assert 0 < m.sum() < 64


def test_stochastic_mirrors_about_half_the_shots_exactly():
    env = ENVS[True]
    actions = np.full((4000,), 0.5, np.float32)
    _, s1 = _shoot(env, actions, seed=1)
    x = np.asarray(env.goal_view(s1))[:, 0]
    m = np.asarray(s1.info["mirrored"])
    hit = 5 * math.tan(math.pi / 8)
    np.testing.assert_allclose(x[~m], hit, atol=1e-5)  # the aimed position ...
    np.testing.assert_allclose(x[m], -hit, atol=1e-5)  # ... or exactly its mirror image
    assert abs(m.mean() - 0.5) < 0.04, m.mean()  # 4000 coins: sd 0.008
    # the same keys give the same coins (pure), other keys other coins
    _, s1b = _shoot(env, actions, seed=1)
    np.testing.assert_array_equal(np.asarray(s1b.info["mirrored"]), m)
    _, s1c = _shoot(env, actions, seed=2)
    assert np.mean(np.asarray(s1c.info["mirrored"]) != m) > 0.3
    # every action: landing is ±(its deterministic landing)
    _, s1d = _shoot(env, ACTIONS, seed=3)
    xd = np.asarray(env.goal_view(s1d))[:, 0]
    np.testing.assert_allclose(np.abs(xd), np.abs(np.resize(LANDINGS, 4000)), atol=1e-5)
    md = np.asarray(s1d.info["mirrored"])
    np.testing.assert_allclose(xd, np.where(md, -1.0, 1.0) * np.resize(LANDINGS, 4000), atol=1e-5)


@pytest.mark.parametrize("mode", ["state", "image"])
def test_render_matches_goal_spec_and_is_deterministic(mode):
    gpim = GPIM(tiny_config(env="archery", goal_render=mode, num_skills=4), Archery())
    views = jnp.array([[-5.0], [-1.25], [0.05], [3.3], [5.0]])
    goals = gpim.render(views)
    assert gpim.goal_spec.shape == goals.shape[1:]
    assert goals.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(gpim.render(views)), np.asarray(goals))
    if mode == "state":
        np.testing.assert_array_equal(np.asarray(goals), np.asarray(views))
        assert gpim.goal_spec.low == (-5.0,) and gpim.goal_spec.high == (5.0,)
    else:
        assert goals.shape[1:] == (IMAGE_HEIGHT, IMAGE_WIDTH, 3) and gpim.goal_spec.kind == "image"
        g = np.asarray(goals)
        assert g.min() >= 0.0 and g.max() <= 1.0
        # the blob sits in the landing column (green is darkest there) and spans the strip's height
        np.testing.assert_array_equal(g[:, 0], g[:, -1])
        cols = g[:, 0, :, 1].argmin(axis=1)
        np.testing.assert_array_equal(cols, [0, 18, 25, 41, 49])  # floor((x + 5) / 10 * 50)
        assert len({g_.tobytes() for g_ in g}) == 5


def test_tiny_train_step_runs_under_jit():
    """The stochastic variant (the one that carries a key through the rollout); the deterministic
    one shares every code path but the coin."""
    cfg = tiny_config(env="archery", goal_render="state", num_envs=8, buffer_size=64)
    env = Archery(stochastic=True)
    state = init_state(cfg, env)
    step = jax.jit(make_train_step(cfg, env), donate_argnums=0)
    for _ in range(3):
        state, metrics = step(state)
    jax.block_until_ready(state)
    assert int(state.train_steps) == 3
    assert int(state.env_steps) == 3 * 2 * 8 * 1  # both policies, T = 1
    assert int(state.mu_buffer.size) == 24 == int(state.theta_buffer.size)
    assert np.all(np.asarray(state.mu_buffer.data["done"][:24]) == 1.0)  # no bootstrapping past the shot
    assert all(np.isfinite(float(v)) for v in metrics.values())
    views = np.asarray(state.mu_buffer.data["next_view"][:24])
    assert np.all(np.abs(views) <= 5.0)
