"""Fused SAC updates: π_μ's and π_θ's SAC steps as one vmapped update give the same result as
two updates in a row, and the train step picks the fused path only where it applies."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from gpim_jax.buffer import buffer_sample
from gpim_jax.config import ConfigError
from gpim_jax.train_step import GPIM, init_state, make_train_step, stack, unstack
from tests.conftest import tiny_config


def _close(a, b, tol=1e-5):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=tol, atol=tol)


def _filled(updates_per_step=0, **kw):
    """A GPIM (trajectory state goals, learned α) and a state whose replay buffers hold one
    train step's rollouts; with updates_per_step 0 that train step does no update."""
    sac = tiny_config().sac.__class__(hidden=32, batch_size=16, learn_alpha=True)
    cfg = tiny_config(goal_render="state", goal_mode="trajectory", sac=sac, updates_per_step=updates_per_step, **kw)
    fill = tiny_config(goal_render="state", goal_mode="trajectory", sac=sac, updates_per_step=0)
    gpim = GPIM(cfg, make_env("nav2d"))
    state, _ = jax.jit(make_train_step(fill, gpim.env))(init_state(cfg, gpim.env))
    return gpim, state


def test_pair_update_equals_two_updates():
    # trajectory goals: π_θ's next goal is explicit, π_μ's is "the same" (None): both paths
    gpim, state = _filled()
    assert gpim.fuse
    mb = buffer_sample(state.mu_buffer, jax.random.PRNGKey(1), 16)
    tb = buffer_sample(state.theta_buffer, jax.random.PRNGKey(2), 16)
    mu_tr, th_tr = gpim.mu_batch(state.disc.params, mb), gpim.theta_batch(state.disc.params, tb)
    keys = jnp.stack([jax.random.PRNGKey(3), jax.random.PRNGKey(4)])

    @jax.jit
    def both(mu, theta):
        pair, (m_mu, m_th) = gpim.pair_update(stack(mu, theta), mu_tr, th_tr, keys)
        mu2, m_mu2 = gpim.mu_sac.update(mu, mu_tr, keys[0])
        th2, m_th2 = gpim.theta_sac.update(theta, th_tr, keys[1])
        return unstack(pair), (m_mu, m_th), (mu2, th2), (m_mu2, m_th2)

    fused, fused_m, seq, seq_m = both(state.mu, state.theta)
    _close(fused, seq)
    _close(fused_m, seq_m)
    assert float(jnp.abs(fused[0].params["actor"]["params"]["MLP_0"]["Dense_0"]["kernel"]
                         - state.mu.params["actor"]["params"]["MLP_0"]["Dense_0"]["kernel"]).max()) > 0  # it moved


def test_padded_goal_features_have_one_width():
    cfg = tiny_config(goal_render="state")  # K = 4 skills, 2-d goals -> width 4
    gpim = GPIM(cfg, make_env("nav2d"))
    f_mu = gpim.mu_sac.encode_goal({}, jax.nn.one_hot(jnp.array([1]), 4))
    f_th = gpim.theta_sac.encode_goal({}, jnp.array([[10.0, 0.0]]))
    np.testing.assert_allclose(np.asarray(f_mu), [[0, 1, 0, 0]])
    np.testing.assert_allclose(np.asarray(f_th), [[1, -1, 0, 0]])  # rescaled to [-1, 1], then zeros


def test_fuse_applies_only_to_parameter_free_vector_goals():
    nav = make_env("nav2d")
    assert GPIM(tiny_config(goal_render="state"), nav).fuse
    assert not GPIM(tiny_config(goal_render="state", fuse_updates="off"), nav).fuse
    assert not GPIM(tiny_config(goal_render="image"), nav).fuse  # a conv encoder with parameters
    with pytest.raises(ConfigError, match="fuse_updates on needs"):
        GPIM(tiny_config(goal_render="image", fuse_updates="on"), nav)
    with pytest.raises(ConfigError, match="fuse_updates must be"):
        tiny_config(fuse_updates="maybe")


def test_update_unroll_gives_the_same_updates():
    """config.update_unroll only changes how the update loop (``GPIM.learn``, Step III) is laid
    out (lax.scan unroll): the same updates, in the same order, on the same batches and keys. 5
    updates with unroll 2 also covers a trip count the unroll does not divide. Only the update loop
    is compiled, on buffers filled by one train step; it is the same code for every goal mode and
    render."""
    gpim, state = _filled(updates_per_step=5)
    outs = []
    for unroll in (1, 2):
        learn = jax.jit(GPIM(dataclasses.replace(gpim.config, update_unroll=unroll), gpim.env).learn)
        mu, theta, disc = state.mu, state.theta, state.disc
        for i in range(2):
            mu, theta, disc, m = learn(mu, theta, disc, state.mu_buffer, state.theta_buffer, state.env_steps,
                                       jax.random.PRNGKey(i))
        assert m["disc_loss"].shape == (5,)  # one row per update
        outs.append((mu, theta, disc, m))  # params, targets, optimiser moments, α
    _close(outs[0], outs[1], tol=1e-5)
    # and the updates did change the parameters (the comparison is not of two untouched states)
    moved = max(float(np.abs(np.asarray(a) - np.asarray(b)).max())
                for a, b in zip(jax.tree_util.tree_leaves(state.mu.params), jax.tree_util.tree_leaves(outs[0][0].params)))
    assert moved > 1e-4


def test_update_unroll_must_be_positive():
    with pytest.raises(ConfigError, match="update_unroll must be >= 1"):
        tiny_config(update_unroll=0)
