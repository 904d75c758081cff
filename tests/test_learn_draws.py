"""``GPIM.learn`` draws every update's replay slots and SAC keys before its loop
(``GPIM.draws``): the same draws, update by update, as ``learn_step`` makes from that update's key,
so the loop computes what a scan of ``learn_step`` calls computes (bit for bit on this CPU)."""

import jax
import numpy as np

from envs import make_env
from gpim_jax.buffer import buffer_indices, buffer_sample, buffer_take
from gpim_jax.train_step import GPIM, init_state, make_train_step, stack, unstack
from tests.conftest import tiny_config


def _filled(cfg):
    env = make_env(cfg.env)
    state = init_state(cfg, env)
    step = jax.jit(make_train_step(cfg, env))
    for _ in range(2):
        state, _ = step(state)
    return GPIM(cfg, env), state


def test_buffer_indices_are_block_slots_and_take_reads_them():
    """With S = 2 shards: ``[S, batch / S]`` slots, each within its block's valid part, and
    ``buffer_take`` returns row ``s·C + idx[s, j]`` of every leaf (C = the block size), block 0's
    first; ``buffer_sample`` is the two together."""
    cfg = tiny_config(data_shards=2)
    _, state = _filled(cfg)
    key = jax.random.PRNGKey(3)
    for buf in (state.mu_buffer, state.theta_buffer):
        idx = buffer_indices(buf, key, 8)
        assert idx.shape == (2, 4) and 0 <= int(idx.min()) and int(idx.max()) < buf.size // 2
        rows = np.concatenate([s * buf.block_size + np.asarray(idx[s]) for s in range(2)])
        for leaf, got, sampled in zip(jax.tree_util.tree_leaves(buf.data), jax.tree_util.tree_leaves(buffer_take(buf, idx)),
                                      jax.tree_util.tree_leaves(buffer_sample(buf, key, 8))):
            np.testing.assert_array_equal(got, np.asarray(leaf)[rows])
            np.testing.assert_array_equal(sampled, got)


def test_learn_is_a_loop_of_learn_steps_with_their_own_keys():
    cfg = tiny_config(updates_per_step=3, theta_mu_share=0.25)
    g, state = _filled(cfg)
    key = jax.random.PRNGKey(11)
    args = (state.mu_buffer, state.theta_buffer, state.env_steps)
    # the hoisted draws are the per-key ones, exactly
    keys = jax.random.split(key, cfg.updates_per_step)
    batched = jax.jit(jax.vmap(lambda k: g.draws(k, *args[:2])))(keys)
    assert set(batched) == {"mb", "tb", "mu_upd", "th_upd", "share"}
    for i, k in enumerate(keys):
        one = jax.jit(g.draws)(k, *args[:2])
        for name in one:
            np.testing.assert_array_equal(batched[name][i], one[name])
    assert not np.array_equal(batched["mb"][0], batched["mb"][1])  # each update draws its own slots
    # learn (one scan over the hoisted draws) against a scan of learn_step, each trip drawing
    # from its own key inside the loop (learn before the draws were hoisted)
    mu, theta, disc, m = jax.jit(g.learn)(state.mu, state.theta, state.disc, *args, key)
    carry = (stack(state.mu, state.theta), None, state.disc) if g.fuse else (state.mu, state.theta, state.disc)

    @jax.jit
    def in_loop(carry):
        return jax.lax.scan(lambda c, k: g.learn_step(c, k, *args), carry, keys)

    carry, mk = in_loop(carry)
    want_mu, want_theta = unstack(carry[0]) if g.fuse else carry[:2]
    for got, want in ((mu, want_mu), (theta, want_theta), (disc, carry[2])):
        for a, b in zip(jax.tree_util.tree_leaves(got.params), jax.tree_util.tree_leaves(want.params)):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(m["theta/reward"], mk["theta/reward"])


def test_metrics_every_reads_metrics_from_a_trial_update_and_learns_the_same():
    """``metrics_every`` k: the learners after the loop are those of k = 1 (the same draws and
    updates; metrics off the loop change nothing they learn), and the metrics are, per chunk of k
    updates, those of one more update on the chunk's reading draws, not applied."""
    k, U = 2, 4
    cfg1 = tiny_config(updates_per_step=U)
    cfgk = tiny_config(updates_per_step=U, metrics_every=k)
    g1, state = _filled(cfg1)
    gk = GPIM(cfgk, make_env(cfgk.env))
    key = jax.random.PRNGKey(7)
    args = (state.mu_buffer, state.theta_buffer, state.env_steps)
    mu1, th1, d1, m1 = jax.jit(g1.learn)(state.mu, state.theta, state.disc, *args, key)
    muk, thk, dk, mk = jax.jit(gk.learn)(state.mu, state.theta, state.disc, *args, key)
    for a, b in zip(jax.tree_util.tree_leaves((mu1, th1, d1)), jax.tree_util.tree_leaves((muk, thk, dk))):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    assert set(mk) == set(m1) and all(v.shape == (U // k,) for v in mk.values())
    # by hand: k updates on the first k draws, then the trial update's metrics on the reading draws
    draws = jax.vmap(lambda kk: g1.draws(kk, *args[:2]))(jax.random.split(key, U))
    # the readings' draws: from the keys after the updates' ones (split(key, U + U/k)[U:])
    reads = jax.vmap(lambda kk: g1.draws(kk, *args[:2]))(jax.random.split(key, U + U // k)[U:])
    carry = (stack(state.mu, state.theta), None, state.disc) if g1.fuse else (state.mu, state.theta, state.disc)
    one = jax.jit(lambda c, d: g1.learn_step(c, None, *args, draws=d))
    for c_i in range(U // k):
        for i in range(c_i * k, (c_i + 1) * k):
            carry, _ = one(carry, jax.tree_util.tree_map(lambda x: x[i], draws))
        _, want = one(carry, jax.tree_util.tree_map(lambda x: x[c_i], reads))
        for name in m1:
            np.testing.assert_allclose(mk[name][c_i], want[name], rtol=1e-5, atol=1e-6, err_msg=name)
    # a reading is not a training batch's: the loop's own first-chunk metrics differ from it
    assert not np.allclose(np.asarray(m1["mu/critic_loss"][:k]).mean(), mk["mu/critic_loss"][0])
    # the train step with it: the same learners and metric names as k = 1, every metric finite
    s1, m1_step = jax.jit(make_train_step(cfg1, make_env(cfg1.env)))(state)
    sk, mk_step = jax.jit(make_train_step(cfgk, make_env(cfgk.env)))(state)
    assert set(mk_step) == set(m1_step) and all(np.isfinite(np.asarray(v)).all() for v in mk_step.values())
    for a, b in zip(jax.tree_util.tree_leaves((s1.mu.params, s1.disc.params)),
                    jax.tree_util.tree_leaves((sk.mu.params, sk.disc.params))):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_metrics_every_must_divide_the_updates():
    import pytest

    from gpim_jax.config import ConfigError

    with pytest.raises(ConfigError, match="metrics_every"):
        tiny_config(updates_per_step=6, metrics_every=4)
    with pytest.raises(ConfigError, match="metrics_every"):
        tiny_config(metrics_every=0)
