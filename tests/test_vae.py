"""The β-VAE goal encoder: loss terms on known inputs, ablation flags, and the w/o Pol stop-gradient."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.config import EncoderConfig, SACConfig
from gpim_jax.networks import VAEGoalEncoder, gaussian_kl
from gpim_jax.sac import SAC, Obs, Transition


def test_kl_of_standard_normal_is_zero_and_known_values():
    z = jnp.zeros((3, 2))
    np.testing.assert_allclose(np.asarray(gaussian_kl(z, z)), 0.0, atol=1e-7)
    # KL(N(1, 1) || N(0, 1)) = 1/2 per dim; KL(N(0, e) || N(0, 1)) = (e - 1 - 1)/2 per dim
    np.testing.assert_allclose(float(gaussian_kl(jnp.ones((1, 2)), jnp.zeros((1, 2)))[0]), 1.0, rtol=1e-6)
    np.testing.assert_allclose(
        float(gaussian_kl(jnp.zeros((1, 1)), jnp.ones((1, 1)))[0]), 0.5 * (np.e - 2.0), rtol=1e-6
    )


def _enc(**kw):
    return VAEGoalEncoder(goal_shape=(2,), z_dim=2, hidden=16, low=(0.0, 0.0), high=(10.0, 10.0), **kw)


@pytest.mark.parametrize("image", [False, True])
def test_dis_loss_is_alpha_recon_plus_beta_kl_and_flags_switch_terms_off(image):
    shape = (50, 50, 3) if image else (2,)
    goal = jax.random.uniform(jax.random.PRNGKey(0), (8,) + shape) * (1.0 if image else 10.0)
    kw = dict(goal_shape=shape, z_dim=2, hidden=16)
    if not image:
        kw.update(low=(0.0, 0.0), high=(10.0, 10.0))
    params = VAEGoalEncoder(**kw).init(jax.random.PRNGKey(1), goal)
    assert "dec_mlp" in params["params"]  # init creates the decoder too
    key = jax.random.PRNGKey(2)
    losses = {}
    for a, b in [(1.0, 1.0), (0.0, 1.0), (1.0, 0.0), (2.0, 3.0)]:
        loss, m = VAEGoalEncoder(alpha=a, beta=b, **kw).apply(params, goal, key, method="loss")
        losses[(a, b)] = (float(loss), float(m["vae_recon"]), float(m["vae_kl"]))
    rec, kl = losses[(1.0, 1.0)][1:]
    assert rec > 0 and kl > 0
    np.testing.assert_allclose(losses[(1.0, 1.0)][0], rec + kl, rtol=1e-5)
    np.testing.assert_allclose(losses[(0.0, 1.0)][0], kl, rtol=1e-5)  # w/o Rec: only the KL term
    np.testing.assert_allclose(losses[(1.0, 0.0)][0], rec, rtol=1e-5)  # w/o KL: only the reconstruction
    np.testing.assert_allclose(losses[(2.0, 3.0)][0], 2 * rec + 3 * kl, rtol=1e-5)


def test_recon_term_is_squared_error_of_the_decoded_mean_when_variance_is_tiny():
    enc = _enc()
    goal = jnp.array([[1.0, 9.0], [5.0, 5.0]])
    params = enc.init(jax.random.PRNGKey(0), goal)
    # force log σ² to its floor, so z = μ and recon = ‖D(μ) − g'‖² with g' the goal in [-1, 1]
    p = jax.tree_util.tree_map(lambda x: x, params)
    p["params"]["log_var_head"]["bias"] = jnp.full((2,), -50.0)
    p["params"]["log_var_head"]["kernel"] = jnp.zeros_like(p["params"]["log_var_head"]["kernel"])
    _, m = enc.apply(p, goal, jax.random.PRNGKey(3), method="loss")
    mean, _ = enc.apply(p, goal, method="encode")
    recon = enc.apply(p, mean, method="decode")
    want = jnp.sum((recon - (goal / 5.0 - 1.0)) ** 2, -1).mean()
    np.testing.assert_allclose(float(m["vae_recon"]), float(want), rtol=1e-3)


def _q_grad_into_encoder(policy_grad: bool):
    """Gradient of π_θ's Q loss (only: α = β = 0) with respect to the encoder's parameters."""
    enc = VAEGoalEncoder(goal_shape=(2,), z_dim=2, hidden=16, alpha=0.0, beta=0.0,
                         policy_grad=policy_grad, low=(0.0, 0.0), high=(10.0, 10.0))
    sac = SAC(SACConfig(hidden=16, batch_size=8), 2, enc)
    b = 8
    k = jax.random.split(jax.random.PRNGKey(0), 5)
    obs = Obs(state=jax.random.normal(k[0], (b, 2)), goal=jax.random.uniform(k[1], (b, 2)) * 10)
    batch = Transition(obs=obs, action=jnp.tanh(jax.random.normal(k[2], (b, 2))),
                       reward=jax.random.normal(k[3], (b,)), discount=jnp.ones((b,)),
                       next_obs=Obs(state=obs.state + 0.1, goal=None))
    state = sac.init(k[4], obs)
    new_state, m = jax.jit(sac.update)(state, batch, jax.random.PRNGKey(7))
    assert float(m["critic_loss"]) > 0
    moved = jax.tree_util.tree_map(
        lambda a, b: float(jnp.abs(a - b).max()), state.params["encoder"], new_state.params["encoder"]
    )
    return max(jax.tree_util.tree_leaves(moved)), new_state, state


def test_without_pol_the_q_loss_does_not_reach_the_encoder():
    moved_with, _, _ = _q_grad_into_encoder(policy_grad=True)
    moved_without, new, old = _q_grad_into_encoder(policy_grad=False)
    assert moved_with > 1e-6  # the Q loss trains E ...
    assert moved_without == 0.0  # ... unless w/o Pol stops its gradient
    # the critic itself still learns in w/o Pol
    d = jax.tree_util.tree_map(lambda a, b: float(jnp.abs(a - b).max()), old.params["critic"], new.params["critic"])
    assert max(jax.tree_util.tree_leaves(d)) > 1e-6


def test_vae_config_builds_the_encoder_with_its_flags():
    from envs import make_env
    from gpim_jax.config import ConfigError, GPIMConfig
    from gpim_jax.train_step import GPIM

    enc = EncoderConfig(kind="vae", z_dim=3, vae_alpha=0.0, vae_beta=2.0, vae_policy_grad=False)
    g = GPIM(GPIMConfig(encoder=enc), make_env("nav2d"))
    e = g.theta_sac.encoder
    assert isinstance(e, VAEGoalEncoder) and e.is_image
    assert (e.z_dim, e.alpha, e.beta, e.policy_grad) == (3, 0.0, 2.0, False)
    with pytest.raises(ConfigError):
        EncoderConfig(kind="vae", vae_beta=-1.0)
    with pytest.raises(ConfigError):
        GPIM(GPIMConfig(encoder=EncoderConfig(kind="vae", patch=7)), make_env("nav2d"))


def test_foreground_encoder_does_not_see_the_background_colour():
    from envs.colour_shape import BACKGROUNDS, shape_image
    from gpim_jax.networks import foreground_on_black

    combos = jnp.arange(4)
    grey = jax.vmap(lambda c: shape_image(c, BACKGROUNDS["grey"]))(combos)
    white = jax.vmap(lambda c: shape_image(c, BACKGROUNDS["white"]))(combos)
    black = jax.vmap(lambda c: shape_image(c, (0.0, 0.0, 0.0)))(combos)
    # re-composited on black, a grey- or white-background picture is the black-background one
    np.testing.assert_allclose(np.asarray(foreground_on_black(grey)), np.asarray(black), atol=1e-4)
    np.testing.assert_allclose(np.asarray(foreground_on_black(white)), np.asarray(black), atol=1e-4)
    kw = dict(goal_shape=(50, 50, 3), z_dim=2, hidden=16)
    plain, fg = VAEGoalEncoder(**kw), VAEGoalEncoder(foreground=True, **kw)
    params = plain.init(jax.random.PRNGKey(0), grey)
    gap = lambda enc: float(jnp.abs(enc.apply(params, grey) - enc.apply(params, white)).max())
    spread = float(jnp.abs(fg.apply(params, grey) - fg.apply(params, grey)[::-1]).max())
    assert spread > 1e-3
    assert gap(fg) < 1e-3 * spread  # grey and white goals encode alike ...
    assert gap(plain) > 0.3 * spread  # ... which the plain encoder does not do
    # the reconstruction target is the re-composited picture too
    _, m_g = fg.apply(params, grey, jax.random.PRNGKey(1), method="loss")
    _, m_w = fg.apply(params, white, jax.random.PRNGKey(1), method="loss")
    np.testing.assert_allclose(float(m_g["vae_recon"]), float(m_w["vae_recon"]), rtol=1e-4)


def test_vae_batch_takes_dis_loss_on_the_first_goals_only():
    goal = jax.random.uniform(jax.random.PRNGKey(0), (8, 2)) * 10.0
    params = _enc().init(jax.random.PRNGKey(1), goal)
    key = jax.random.PRNGKey(2)
    part, _ = _enc(loss_batch=3).apply(params, goal, key, method="loss")
    first, _ = _enc().apply(params, goal[:3], key, method="loss")
    whole, _ = _enc().apply(params, goal, key, method="loss")
    np.testing.assert_allclose(float(part), float(first), rtol=1e-6)
    assert abs(float(part) - float(whole)) > 1e-4


def test_foreground_and_vae_batch_are_checked_before_any_compile():
    from envs import make_env
    from gpim_jax.config import ConfigError, GPIMConfig, SACConfig
    from gpim_jax.train_step import GPIM

    with pytest.raises(ConfigError, match="vae_batch"):
        EncoderConfig(kind="vae", vae_batch=0)
    with pytest.raises(ConfigError, match="exceeds sac.batch_size"):
        GPIM(GPIMConfig(encoder=EncoderConfig(kind="vae", vae_batch=64), sac=SACConfig(batch_size=32)), make_env("nav2d"))
    with pytest.raises(ConfigError, match="foreground needs image goals"):
        GPIM(GPIMConfig(env="colour_shape", encoder=EncoderConfig(kind="vae", foreground=True)), make_env("colour_shape"))
    g = GPIM(GPIMConfig(env="colour_shape", goal_render="image", encoder=EncoderConfig(kind="vae", foreground=True, vae_batch=16)),
             make_env("colour_shape"))
    assert g.theta_sac.encoder.foreground and g.theta_sac.encoder.loss_batch == 16
