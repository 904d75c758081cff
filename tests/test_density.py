"""The state-marginal bonus of π_μ's reward (DiscConfig.density_lambda, the paper's maze variant):
r' = λ·[log q_φ(ω|s') − log p(ω)] + (λ − 1)·log q_ν(s'), q_ν a Gaussian-mixture density."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.config import ConfigError, DiscConfig
from gpim_jax.discriminator import Discriminator


def make(lam=0.5, components=4, lr=3e-2):
    cfg = DiscConfig(hidden=16, lr=lr, density_lambda=lam, density_components=components, density_min_std=0.05)
    return Discriminator(cfg, 4, (0.0, 0.0), (1.0, 1.0))


def test_off_by_default_keeps_the_plain_parameter_tree():
    d = Discriminator(DiscConfig(), 4, (0.0, 0.0), (1.0, 1.0))
    assert not d.with_density and "params" in jax.jit(d.init)(jax.random.PRNGKey(0)).params


def test_reward_mixes_the_two_terms_by_lambda():
    d = make(lam=0.3)

    @jax.jit
    def rewards(k_init, k_views):  # (one program)
        s = d.init(k_init)
        v = jax.random.uniform(k_views, (6, 2))
        skill = jnp.arange(6) % 4
        plain = d.reward(s.params, v, skill)  # π_θ's reward: no density term
        explore = d.reward(s.params, v, skill, explore=True)
        logq = jnp.take_along_axis(d.log_probs(s.params, v), skill[:, None], axis=-1)[:, 0] + jnp.log(4.0)
        return plain, explore, logq, d.log_density(s.params, v)

    plain, explore, logq, log_density = map(np.asarray, rewards(jax.random.PRNGKey(0), jax.random.PRNGKey(1)))
    np.testing.assert_allclose(plain, logq, atol=1e-5)
    np.testing.assert_allclose(explore, 0.3 * logq - 0.7 * log_density, atol=1e-5)


def test_density_learns_visit_frequencies_so_rare_outcomes_pay_more():
    """Views at three points visited 70/20/10 % of the time: after fitting, log q_ν differences
    approach the log frequency ratios, and π_μ's bonus is largest at the rarest point."""
    d = make(lam=0.5, components=4)
    state = jax.jit(d.init)(jax.random.PRNGKey(0))
    pts = np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]], np.float32)
    idx = np.array([0] * 7 + [1] * 2 + [2], np.int32)
    views, skill = pts[idx], idx
    step = jax.jit(d.update)
    for _ in range(1500):
        state, m = step(state, views, skill)
    zeros = np.zeros(3, np.int32)
    logp, r, rq = map(np.asarray, jax.jit(lambda params, pts: (
        d.log_density(params, pts), d.reward(params, pts, zeros, explore=True), d.reward(params, pts, zeros)))(
        state.params, pts))
    np.testing.assert_allclose(logp[0] - logp[1], np.log(7 / 2), atol=0.35)
    np.testing.assert_allclose(logp[0] - logp[2], np.log(7), atol=0.35)
    # same skill everywhere, so q_φ's term is equal and the density term orders the rewards
    bonus = r - 0.5 * rq
    assert bonus[2] > bonus[1] > bonus[0]
    assert np.isfinite(float(m["density_nll"]))


@pytest.mark.parametrize("bad", [{"density_lambda": 1.5}, {"density_lambda": -0.1},
                                 {"density_components": 0}, {"density_min_std": 0.0}])
def test_bad_values_are_one_line_errors(bad):
    with pytest.raises(ConfigError, match="disc.density"):
        DiscConfig(**bad)
