"""sac.parallel_update: the actor's step reads the critic from before this update (brax's order),
the critic's step is unchanged; parallel_disc: π_θ's rewards come from q_φ before its step."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax

from envs import make_env
from gpim_jax.buffer import buffer_sample
from gpim_jax.config import SACConfig
from gpim_jax.sac import SAC, Obs
from gpim_jax.train_step import GPIM, init_state, make_train_step, stack
from tests.conftest import tiny_config
from tests.test_stacked_critic import _batch, _close


def test_parallel_update_actor_reads_the_critic_before_the_step():
    cfg = SACConfig(hidden=16, batch_size=8, learn_alpha=True, lr=0.05, parallel_update=False)
    seq, par = SAC(cfg, action_size=2, state_size=4), SAC(dataclasses.replace(cfg, parallel_update=True), 2, state_size=4)
    state = seq.init(jax.random.PRNGKey(1), Obs(jnp.zeros((1, 4)), jnp.zeros((1, 3))))
    tr, key = _batch(jax.random.PRNGKey(2)), jax.random.PRNGKey(3)
    s_seq, _ = jax.jit(seq.update)(state, tr, key)
    s_par, _ = jax.jit(par.update)(state, tr, key)
    _close(s_par.params["critic"], s_seq.params["critic"], tol=0)  # the critic's step is the same
    _close(s_par.target_params, s_seq.target_params, tol=0)
    # the actor's step, by hand, against the critic before the step
    _, k_pi, _ = jax.random.split(key, 3)
    feat = seq.join(tr.obs.state, seq.encode_goal({}, tr.obs.goal))
    alpha = jnp.exp(state.log_alpha)

    def loss(ap, critic):
        return par.actor_objective(ap, critic, feat, alpha, k_pi)[0]

    for critic, new in ((state.params["critic"], s_par), (s_seq.params["critic"], s_seq)):
        g = jax.grad(loss)(state.params["actor"], critic)
        upd, _ = par.optimizer.update(g, state.actor_opt_state, state.params["actor"])
        _close(new.params["actor"], optax.apply_updates(state.params["actor"], upd))
    diff = jax.tree_util.tree_map(lambda a, b: jnp.abs(a - b).max(), s_par.params["actor"], s_seq.params["actor"])
    assert max(jax.tree_util.tree_leaves(diff)) > 1e-6  # the two orders give different actors


def test_parallel_disc_rewards_theta_with_disc_before_its_step():
    sac = tiny_config().sac.__class__(hidden=16, batch_size=8)
    fill = tiny_config(goal_render="state", goal_mode="trajectory", sac=sac, updates_per_step=0, parallel_disc=False)
    g_seq = GPIM(dataclasses.replace(fill, updates_per_step=1), make_env("nav2d"))
    g_par = GPIM(dataclasses.replace(fill, updates_per_step=1, parallel_disc=True), g_seq.env)
    state, _ = jax.jit(make_train_step(fill, g_seq.env))(init_state(fill, g_seq.env))
    key = jax.random.PRNGKey(7)
    carry = (stack(state.mu, state.theta), None, state.disc)
    out = {}
    for name, g in (("seq", g_seq), ("par", g_par)):
        assert g.fuse
        (_, _, disc), m = jax.jit(g.learn_step)(carry, key, state.mu_buffer, state.theta_buffer, state.env_steps)
        out[name] = (disc, m)
    _close(out["par"][0].params, out["seq"][0].params, tol=0)  # q_φ's own step is the same
    _, _, k_tb, _ = jax.random.split(key, 4)
    tb = buffer_sample(state.theta_buffer, k_tb, 8)
    for name, disc in (("par", state.disc), ("seq", out["seq"][0])):
        r = g_seq.theta_batch(disc.params, tb, g_seq.goalless_on(state.env_steps, tb["skill"])).reward.mean()
        np.testing.assert_allclose(out[name][1]["theta/reward"], r, rtol=1e-5, atol=1e-6)
    assert abs(float(out["par"][1]["theta/reward"] - out["seq"][1]["theta/reward"])) > 1e-7


def test_parallel_order_is_the_default_and_saved_configs_keep_their_order():
    """Both parallel fields default on; a config.json saved before they were the default (no such
    fields) reads back sequential, the order that run was trained in; saved fields are kept."""
    import json

    from gpim_jax.config import GPIMConfig
    new = GPIMConfig()
    assert new.sac.parallel_update and new.parallel_disc
    assert GPIMConfig.from_json(new.to_json()) == new
    old = json.loads(new.to_json())
    del old["parallel_disc"], old["sac"]["parallel_update"]
    back = GPIMConfig.from_json(json.dumps(old))
    assert not back.parallel_disc and not back.sac.parallel_update
    assert back == dataclasses.replace(new, parallel_disc=False, sac=dataclasses.replace(new.sac, parallel_update=False))
