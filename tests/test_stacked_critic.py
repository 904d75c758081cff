"""The stacked twin critic (``sac.stacked_critic``, default on) is TwinCritic with its two heads'
weights stacked: the same initial weights, the same Q values, the same SAC update; and the update
loop's metrics, written as one packed vector per update, unpack to what each update returned."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from gpim_jax.config import SACConfig
from gpim_jax.networks import StackedTwinCritic, TwinCritic, stack_twin_params, wide_first_params
from gpim_jax.sac import SAC, Obs, Transition
from gpim_jax.train_step import GPIM, init_state, make_train_step, stack
from tests.conftest import tiny_config


def _close(a, b, tol=1e-5):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=tol, atol=tol)


def test_stacked_critic_computes_twin_critic():
    k = jax.random.split(jax.random.PRNGKey(0), 3)
    feat, act = jax.random.normal(k[0], (7, 5)), jax.random.uniform(k[1], (7, 2), minval=-1, maxval=1)
    twin = TwinCritic((16, 16))
    p = twin.init(k[2], feat, act)
    sp = stack_twin_params(p)
    assert sp["params"]["heads"]["Dense_0"]["kernel"].shape == (2, 7, 16)
    np.testing.assert_array_equal(sp["params"]["heads"]["Dense_2"]["bias"][1], p["params"]["MLP_1"]["Dense_2"]["bias"])
    q_twin, q_stack = twin.apply(p, feat, act), StackedTwinCritic((16, 16)).apply(sp, feat, act)
    assert q_stack.shape == (2, 7)
    np.testing.assert_allclose(q_stack, q_twin, rtol=1e-6, atol=1e-6)
    assert float(jnp.abs(q_twin[0] - q_twin[1]).max()) > 1e-3  # two different heads, in order


def _sac(stacked: bool) -> SAC:
    return SAC(SACConfig(hidden=16, batch_size=8, learn_alpha=True, stacked_critic=stacked, wide_first=False),
               action_size=2, state_size=4)


def _batch(key, b=8):
    k = jax.random.split(key, 5)
    obs = Obs(jax.random.normal(k[0], (b, 4)), jax.random.normal(k[1], (b, 3)))
    nxt = Obs(jax.random.normal(k[2], (b, 4)), obs.goal)
    return Transition(obs=obs, action=jax.random.uniform(k[3], (b, 2), minval=-1, maxval=1),
                      reward=jax.random.normal(k[4], (b,)), discount=jnp.ones((b,)), next_obs=nxt)


def test_stacked_sac_update_equals_twin_update():
    plain, stacked = _sac(False), _sac(True)
    assert stacked.stacked_critic and not plain.stacked_critic
    obs = Obs(jnp.zeros((1, 4)), jnp.zeros((1, 3)))
    s_plain, s_stack = plain.init(jax.random.PRNGKey(1), obs), stacked.init(jax.random.PRNGKey(1), obs)
    # the same initial critic and target, stacked; the actor untouched
    _close(s_stack.params["critic"], stack_twin_params(s_plain.params["critic"]), tol=0)
    _close(s_stack.target_params["critic"], stack_twin_params(s_plain.target_params["critic"]), tol=0)
    _close(s_stack.params["actor"], s_plain.params["actor"], tol=0)
    for i in range(3):  # three updates: critic, target, actor, α and Adam moments all agree
        tr, key = _batch(jax.random.PRNGKey(10 + i)), jax.random.PRNGKey(20 + i)
        s_plain, m_plain = jax.jit(plain.update)(s_plain, tr, key)
        s_stack, m_stack = jax.jit(stacked.update)(s_stack, tr, key)
    _close(s_stack.params["critic"], stack_twin_params(s_plain.params["critic"]))
    _close(s_stack.target_params["critic"], stack_twin_params(s_plain.target_params["critic"]))
    _close(s_stack.params["actor"], s_plain.params["actor"])
    _close(s_stack.log_alpha, s_plain.log_alpha)
    _close(m_stack, m_plain)
    mu_plain = s_plain.critic_opt_state[0].mu["critic"]
    _close(s_stack.critic_opt_state[0].mu["critic"], stack_twin_params(mu_plain))
    moved = s_stack.params["critic"]["params"]["heads"]["Dense_0"]["kernel"] - stack_twin_params(
        plain.init(jax.random.PRNGKey(1), obs).params["critic"])["params"]["heads"]["Dense_0"]["kernel"]
    assert float(jnp.abs(moved).max()) > 1e-4  # the updates moved the weights


def test_stacked_critic_only_for_plain_heads():
    cfg = SACConfig(hidden=16, goal_linear=True)
    assert not SAC(cfg, action_size=2, state_size=4).stacked_critic
    assert SAC(dataclasses.replace(cfg, goal_linear=False), action_size=2, state_size=4).stacked_critic


def test_learn_metrics_unpack_to_each_updates():
    """learn() packs each update's scalar metrics into one vector; unpacked, they are what
    learn_step returned at each update (names, dtypes and values)."""
    sac = tiny_config().sac.__class__(hidden=16, batch_size=8, learn_alpha=True)
    fill = tiny_config(goal_render="state", goal_mode="trajectory", sac=sac, updates_per_step=0)
    cfg = dataclasses.replace(fill, updates_per_step=3)
    g = GPIM(cfg, make_env("nav2d"))
    state, _ = jax.jit(make_train_step(fill, g.env))(init_state(cfg, g.env))
    key = jax.random.PRNGKey(5)

    @jax.jit
    def both(state):
        mu, theta, disc, m = g.learn(state.mu, state.theta, state.disc, state.mu_buffer, state.theta_buffer,
                                     state.env_steps, key)
        carry = (stack(state.mu, state.theta), None, state.disc) \
            if g.fuse else (state.mu, state.theta, state.disc)
        ms = []
        for k in jax.random.split(key, cfg.updates_per_step):
            carry, mk = g.learn_step(carry, k, state.mu_buffer, state.theta_buffer, state.env_steps)
            ms.append(mk)
        return m, jax.tree_util.tree_map(lambda *x: jnp.stack(x), *ms)

    packed, each = both(state)
    assert set(packed) == set(each) and len(packed) > 10
    for name in each:
        assert packed[name].shape == (3,) and packed[name].dtype == each[name].dtype, name
        np.testing.assert_allclose(packed[name], each[name], rtol=1e-5, atol=1e-6, err_msg=name)
    assert np.ptp(np.asarray(packed["mu/critic_loss"])) > 0  # three different updates


def test_saved_configs_keep_their_critic_layout():
    """A run saved before stacked_critic existed (its config.json has no such field) reads back
    with the two-network critic its checkpoints hold; a new run's config keeps its value."""
    import json

    from gpim_jax.config import GPIMConfig

    new = GPIMConfig()
    assert new.sac.stacked_critic and GPIMConfig.from_json(new.to_json()).sac.stacked_critic
    old = json.loads(new.to_json())
    del old["sac"]["stacked_critic"]
    assert GPIMConfig.from_json(json.dumps(old)).sac.stacked_critic is False
    # ... and one saved before wide_first existed, with the stacked first layer
    assert new.sac.wide_first and GPIMConfig.from_json(new.to_json()).sac.wide_first
    del old["sac"]["wide_first"]
    assert GPIMConfig.from_json(json.dumps(old)).sac.wide_first is False


def test_saved_configs_with_removed_options():
    """Runs saved in sessions 43–44 carry sac.wide_critic and update_carry (removed in session 45):
    at their defaults they read back; a run that had one switched on gets a one-line error."""
    import json

    from gpim_jax.config import ConfigError, GPIMConfig

    saved = json.loads(GPIMConfig().to_json())
    saved["sac"]["wide_critic"], saved["update_carry"] = False, "tree"
    assert GPIMConfig.from_json(json.dumps(saved)) == GPIMConfig()
    for sub, name, value in (("sac", "wide_critic", True), (None, "update_carry", "flat")):
        bad = json.loads(json.dumps(saved))
        (bad[sub] if sub else bad)[name] = value
        with pytest.raises(ConfigError, match=f"{name} = {value!r}, an option removed"):
            GPIMConfig.from_json(json.dumps(bad))


def test_wide_first_is_the_stacked_critic():
    """``sac.wide_first``: the first layer of both heads stored as one Dense of twice the width
    (wide_first_params of the stacked parameters): the same Q values on any parameters, the same
    initial critic, and three SAC updates that equal the stacked critic's, Adam moments included
    (each compared through wide_first_params)."""
    k = jax.random.split(jax.random.PRNGKey(0), 4)
    feat, act = jax.random.normal(k[0], (7, 5)), jax.random.uniform(k[1], (7, 2), minval=-1, maxval=1)
    stacked, first = StackedTwinCritic((16, 12)), StackedTwinCritic((16, 12), wide_first=True)
    p = stacked.init(k[2], feat, act)
    leaves, tree = jax.tree_util.tree_flatten(p)
    p = jax.tree_util.tree_unflatten(tree, [x + 0.3 * jax.random.normal(k[3], x.shape) for x in leaves])
    pw = wide_first_params(p, 2)
    assert pw["params"]["first"]["kernel"].shape == (7, 32) and pw["params"]["heads"]["Dense_0"]["kernel"].shape == (2, 16, 12)
    # the tree wide_first_params builds is the one the module itself creates
    assert jax.tree_util.tree_structure(first.init(k[2], feat, act)) == jax.tree_util.tree_structure(pw)
    with jax.default_matmul_precision("highest"):
        q_stack, q_first = stacked.apply(p, feat, act), first.apply(pw, feat, act)
    assert q_first.shape == (2, 7)
    np.testing.assert_allclose(q_first, q_stack, rtol=1e-5, atol=1e-5)
    assert float(jnp.abs(q_stack[0] - q_stack[1]).max()) > 1e-3  # two different heads, in order

    sacs = [SAC(SACConfig(hidden=16, batch_size=8, learn_alpha=True, wide_first=w), action_size=2, state_size=4)
            for w in (False, True)]
    obs = Obs(jnp.zeros((1, 4)), jnp.zeros((1, 3)))
    states = [s.init(jax.random.PRNGKey(1), obs) for s in sacs]
    _close(states[1].params["critic"], wide_first_params(states[0].params["critic"], 2), tol=0)
    with jax.default_matmul_precision("highest"):
        for i in range(3):
            tr, key = _batch(jax.random.PRNGKey(10 + i)), jax.random.PRNGKey(20 + i)
            states = [jax.jit(s.update)(st, tr, key)[0] for s, st in zip(sacs, states)]
    _close(states[1].params["critic"], wide_first_params(states[0].params["critic"], 2))
    _close(states[1].target_params["critic"], wide_first_params(states[0].target_params["critic"], 2))
    _close(states[1].params["actor"], states[0].params["actor"])
    for m in ("mu", "nu"):
        _close(getattr(states[1].critic_opt_state[0], m)["critic"],
               wide_first_params(getattr(states[0].critic_opt_state[0], m)["critic"], 2))
    # it applies only to the stacked critic's own layout: not with fold_bias or two networks
    for other in ({"stacked_critic": False}, {"fold_bias": True}):
        sac = SAC(SACConfig(hidden=16, **other), action_size=2, state_size=4)
        assert not sac.wide_first
        assert "first" not in sac.init(jax.random.PRNGKey(1), obs).params["critic"]["params"]
    assert SAC(SACConfig(hidden=16), action_size=2, state_size=4).wide_first  # the default
