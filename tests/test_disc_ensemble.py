"""The discriminator ensemble and its disagreement bonus (DiscConfig.ensemble / disagreement_bonus)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.config import ConfigError, DiscConfig
from gpim_jax.discriminator import Discriminator


def make(ensemble=1, bonus=0.0, lr=1e-2):
    return Discriminator(DiscConfig(hidden=32, lr=lr, ensemble=ensemble, disagreement_bonus=bonus), 4,
                         (0.0, 0.0), (1.0, 1.0))


def test_one_member_is_the_plain_discriminator():
    d1, d3 = make(), make(3)
    s1 = jax.jit(d1.init)(jax.random.PRNGKey(0))
    assert "params" in s1.params  # the plain flax tree: old checkpoints keep their layout

    @jax.jit
    def run(params, key):
        # three copies of one network: the mean is that network and they agree everywhere
        s3 = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), params)
        v = jax.random.uniform(key, (7, 2))
        return d3.log_probs(s3, v), d1.log_probs(params, v), d3.disagreement(s3, v), d1.disagreement(params, v)

    lp3, lp1, dis3, dis1 = map(np.asarray, run(s1.params, jax.random.PRNGKey(1)))
    np.testing.assert_allclose(lp3, lp1, atol=1e-5)
    np.testing.assert_allclose(dis3, 0.0, atol=1e-5)
    np.testing.assert_allclose(dis1, 0.0, atol=1e-6)


def test_disagreement_is_the_mixture_entropy_gap_by_hand():
    d = make(2)
    # members certain of different skills: H(mean) = log 2, mean H = 0
    member = np.log(np.array([[[1 - 3e-6, 1e-6, 1e-6, 1e-6]], [[1e-6, 1 - 3e-6, 1e-6, 1e-6]]], np.float32))
    d_fixed = Discriminator(d.config, 4, (0.0, 0.0), (1.0, 1.0))
    object.__setattr__(d_fixed, "member_log_probs", lambda p, v: member)
    np.testing.assert_allclose(np.asarray(jax.jit(lambda: d_fixed.disagreement(None, None))()), [np.log(2)], atol=1e-4)
    # the bonus enters π_μ's reward only
    db = Discriminator(DiscConfig(ensemble=2, disagreement_bonus=2.0), 4, (0.0, 0.0), (1.0, 1.0))
    object.__setattr__(db, "member_log_probs", lambda p, v: member)
    skill = np.array([0])
    plain, explore = map(np.asarray, jax.jit(lambda skill: (db.reward(None, None, skill), db.reward(None, None, skill, explore=True)))(skill))
    np.testing.assert_allclose(explore - plain, [2.0 * np.log(2)], atol=1e-3)


def test_training_shrinks_disagreement_where_the_data_is():
    """Members agree on the views they are trained on, and still disagree elsewhere."""
    d = make(5, bonus=1.0)
    state = jax.jit(d.init)(jax.random.PRNGKey(0))
    seen = np.array([[0.1, 0.1], [0.9, 0.1]], np.float32)
    skill = np.array([0, 1])
    unseen = np.array([[0.1, 0.9], [0.9, 0.9]], np.float32)
    disagreement = jax.jit(lambda params, v: d.disagreement(params, v).mean())
    before = float(disagreement(state.params, unseen))
    step = jax.jit(d.update)
    for _ in range(300):
        state, m = step(state, seen, skill)
    assert float(m["disc_accuracy"]) == 1.0
    on_data = float(disagreement(state.params, seen))
    off_data = float(disagreement(state.params, unseen))
    assert on_data < 0.02 and off_data > 5 * on_data and before > 0.0


def test_ensemble_members_learn_independently():
    d = make(3)
    v, skill = np.array([[0.3, 0.3]], np.float32), np.array([2])
    single = Discriminator(DiscConfig(hidden=32), 4, (0.0, 0.0), (1.0, 1.0))

    @jax.jit
    def member_grads(key):  # member 1's part of the ensemble's gradient, and that of its own loss
        params = d.init(key).params
        grads = jax.grad(lambda p: d.loss(p, v, skill)[0])(params)
        p1 = jax.tree_util.tree_map(lambda x: x[1], params)
        g1 = jax.grad(lambda p: single.loss(p, v, skill)[0])(p1)
        return jax.tree_util.tree_map(lambda x: x[1], grads), g1

    # member e's gradient is the gradient of its own loss / E
    grads1, g1 = member_grads(jax.random.PRNGKey(0))
    for a, b in zip(jax.tree_util.tree_leaves(grads1), jax.tree_util.tree_leaves(g1)):
        np.testing.assert_allclose(np.asarray(a) * 3, np.asarray(b), rtol=1e-4, atol=1e-6)


def test_bonus_needs_an_ensemble():
    with pytest.raises(ConfigError, match="needs disc.ensemble >= 2"):
        DiscConfig(disagreement_bonus=1.0)
    with pytest.raises(ConfigError, match="disc.ensemble must be"):
        DiscConfig(ensemble=0)
