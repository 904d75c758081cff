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
    s1 = d1.init(jax.random.PRNGKey(0))
    assert "params" in s1.params  # the plain flax tree: old checkpoints keep their layout
    # three copies of one network: the mean is that network and they agree everywhere
    s3 = jax.tree_util.tree_map(lambda x: jnp.stack([x] * 3), s1.params)
    v = jax.random.uniform(jax.random.PRNGKey(1), (7, 2))
    np.testing.assert_allclose(np.asarray(d3.log_probs(s3, v)), np.asarray(d1.log_probs(s1.params, v)), atol=1e-5)
    np.testing.assert_allclose(np.asarray(d3.disagreement(s3, v)), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(d1.disagreement(s1.params, v)), 0.0, atol=1e-6)


def test_disagreement_is_the_mixture_entropy_gap_by_hand():
    d = make(2)
    # members certain of different skills: H(mean) = log 2, mean H = 0
    member = jnp.log(jnp.array([[[1 - 3e-6, 1e-6, 1e-6, 1e-6]], [[1e-6, 1 - 3e-6, 1e-6, 1e-6]]]))
    d_fixed = Discriminator(d.config, 4, (0.0, 0.0), (1.0, 1.0))
    object.__setattr__(d_fixed, "member_log_probs", lambda p, v: member)
    np.testing.assert_allclose(np.asarray(d_fixed.disagreement(None, None)), [np.log(2)], atol=1e-4)
    # the bonus enters π_μ's reward only
    db = Discriminator(DiscConfig(ensemble=2, disagreement_bonus=2.0), 4, (0.0, 0.0), (1.0, 1.0))
    object.__setattr__(db, "member_log_probs", lambda p, v: member)
    skill = jnp.array([0])
    plain, explore = db.reward(None, None, skill), db.reward(None, None, skill, explore=True)
    np.testing.assert_allclose(np.asarray(explore - plain), [2.0 * np.log(2)], atol=1e-3)


def test_training_shrinks_disagreement_where_the_data_is():
    """Members agree on the views they are trained on, and still disagree elsewhere."""
    d = make(5, bonus=1.0)
    state = d.init(jax.random.PRNGKey(0))
    seen = jnp.array([[0.1, 0.1], [0.9, 0.1]])
    skill = jnp.array([0, 1])
    unseen = jnp.array([[0.1, 0.9], [0.9, 0.9]])
    before = float(d.disagreement(state.params, unseen).mean())
    step = jax.jit(d.update)
    for _ in range(300):
        state, m = step(state, seen, skill)
    assert float(m["disc_accuracy"]) == 1.0
    on_data = float(d.disagreement(state.params, seen).mean())
    off_data = float(d.disagreement(state.params, unseen).mean())
    assert on_data < 0.02 and off_data > 5 * on_data and before > 0.0


def test_ensemble_members_learn_independently():
    d = make(3)
    state = d.init(jax.random.PRNGKey(0))
    v, skill = jnp.array([[0.3, 0.3]]), jnp.array([2])
    grads = jax.grad(lambda p: d.loss(p, v, skill)[0])(state.params)
    # member e's gradient is the gradient of its own loss / E
    single = Discriminator(DiscConfig(hidden=32), 4, (0.0, 0.0), (1.0, 1.0))
    p1 = jax.tree_util.tree_map(lambda x: x[1], state.params)
    g1 = jax.grad(lambda p: single.loss(p, v, skill)[0])(p1)
    for a, b in zip(jax.tree_util.tree_leaves(jax.tree_util.tree_map(lambda x: x[1], grads)), jax.tree_util.tree_leaves(g1)):
        np.testing.assert_allclose(np.asarray(a) * 3, np.asarray(b), rtol=1e-4, atol=1e-6)


def test_bonus_needs_an_ensemble():
    with pytest.raises(ConfigError, match="needs disc.ensemble >= 2"):
        DiscConfig(disagreement_bonus=1.0)
    with pytest.raises(ConfigError, match="disc.ensemble must be"):
        DiscConfig(ensemble=0)
