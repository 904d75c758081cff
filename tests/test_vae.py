"""The β-VAE goal encoder: loss terms on known inputs, ablation flags, and the w/o Pol stop-gradient."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.config import EncoderConfig, SACConfig
from gpim_jax.networks import VAEGoalEncoder, gaussian_kl
from gpim_jax.sac import SAC, Obs, Transition


def test_kl_of_standard_normal_is_zero_and_known_values():
    z = np.zeros((3, 2), np.float32)
    one = lambda *shape: np.ones(shape, np.float32)  # noqa: E731
    kls = jax.jit(lambda *args: [gaussian_kl(m, v) for m, v in zip(args[::2], args[1::2])])(
        z, z, one(1, 2), 0 * one(1, 2), 0 * one(1, 1), one(1, 1))
    np.testing.assert_allclose(np.asarray(kls[0]), 0.0, atol=1e-7)
    # KL(N(1, 1) || N(0, 1)) = 1/2 per dim; KL(N(0, e) || N(0, 1)) = (e - 1 - 1)/2 per dim
    np.testing.assert_allclose(float(kls[1][0]), 1.0, rtol=1e-6)
    np.testing.assert_allclose(float(kls[2][0]), 0.5 * (np.e - 2.0), rtol=1e-6)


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
    flags = [(1.0, 1.0), (0.0, 1.0), (1.0, 0.0), (2.0, 3.0)]
    # (the init stays eager: its ops are the ones test_foreground_encoder_... and the others run)
    every = jax.jit(lambda params, goal, key: [VAEGoalEncoder(alpha=a, beta=b, **kw).apply(params, goal, key, method="loss")
                                               for a, b in flags])(params, goal, key)
    losses = {}
    for (a, b), (loss, m) in zip(flags, every):
        losses[(a, b)] = (float(loss), float(m["vae_recon"]), float(m["vae_kl"]))
    rec, kl = losses[(1.0, 1.0)][1:]
    assert rec > 0 and kl > 0
    np.testing.assert_allclose(losses[(1.0, 1.0)][0], rec + kl, rtol=1e-5)
    np.testing.assert_allclose(losses[(0.0, 1.0)][0], kl, rtol=1e-5)  # w/o Rec: only the KL term
    np.testing.assert_allclose(losses[(1.0, 0.0)][0], rec, rtol=1e-5)  # w/o KL: only the reconstruction
    np.testing.assert_allclose(losses[(2.0, 3.0)][0], 2 * rec + 3 * kl, rtol=1e-5)


def test_recon_term_is_squared_error_of_the_decoded_mean_when_variance_is_tiny():
    enc = _enc()
    goal = np.array([[1.0, 9.0], [5.0, 5.0]], np.float32)
    params = enc.init(jax.random.PRNGKey(0), goal)
    # force log σ² to its floor, so z = μ and recon = ‖D(μ) − g'‖² with g' the goal in [-1, 1]
    p = jax.tree_util.tree_map(np.asarray, params)
    p["params"]["log_var_head"]["bias"] = np.full((2,), -50.0, np.float32)
    p["params"]["log_var_head"]["kernel"] = np.zeros_like(p["params"]["log_var_head"]["kernel"])

    @jax.jit
    def recon_and_want(p, goal):
        _, m = enc.apply(p, goal, jax.random.PRNGKey(3), method="loss")
        mean, _ = enc.apply(p, goal, method="encode")
        recon = enc.apply(p, mean, method="decode")
        return m["vae_recon"], jnp.sum((recon - (goal / 5.0 - 1.0)) ** 2, -1).mean()

    got, want = recon_and_want(p, goal)
    np.testing.assert_allclose(float(got), float(want), rtol=1e-3)


def _q_grad_into_encoder(policy_grad: bool):
    """Gradient of π_θ's Q loss (only: α = β = 0) with respect to the encoder's parameters."""
    enc = VAEGoalEncoder(goal_shape=(2,), z_dim=2, hidden=16, alpha=0.0, beta=0.0,
                         policy_grad=policy_grad, low=(0.0, 0.0), high=(10.0, 10.0))
    sac = SAC(SACConfig(hidden=16, batch_size=8), 2, enc)
    b = 8
    k = jax.random.split(jax.random.PRNGKey(0), 5)
    # (host math on the random draws; the eager draws and init are the same for both calls)
    obs = Obs(state=np.asarray(jax.random.normal(k[0], (b, 2))), goal=np.asarray(jax.random.uniform(k[1], (b, 2))) * 10)
    batch = Transition(obs=obs, action=np.tanh(np.asarray(jax.random.normal(k[2], (b, 2)))),
                       reward=jax.random.normal(k[3], (b,)), discount=np.ones((b,), np.float32),
                       next_obs=Obs(state=obs.state + np.float32(0.1), goal=None))
    state = sac.init(k[4], obs)
    new_state, m = jax.jit(sac.update)(state, batch, jax.random.PRNGKey(7))
    assert float(m["critic_loss"]) > 0
    state, new_state = jax.tree_util.tree_map(np.asarray, (state, new_state))
    moved = jax.tree_util.tree_map(
        lambda a, b: float(np.abs(a - b).max()), state.params["encoder"], new_state.params["encoder"]
    )
    return max(jax.tree_util.tree_leaves(moved)), new_state, state


def test_without_pol_the_q_loss_does_not_reach_the_encoder():
    moved_with, _, _ = _q_grad_into_encoder(policy_grad=True)
    moved_without, new, old = _q_grad_into_encoder(policy_grad=False)
    assert moved_with > 1e-6  # the Q loss trains E ...
    assert moved_without == 0.0  # ... unless w/o Pol stops its gradient
    # the critic itself still learns in w/o Pol
    d = jax.tree_util.tree_map(lambda a, b: float(np.abs(a - b).max()), old.params["critic"], new.params["critic"])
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
    from gpim_jax.networks import foreground_on_black

    grey, white = _colour_shape_pictures("grey"), _colour_shape_pictures("white")
    black = np.asarray(_pictures_on(np.zeros(3, np.float32)))
    # re-composited on black, a grey- or white-background picture is the black-background one
    on_black = jax.jit(foreground_on_black)
    np.testing.assert_allclose(np.asarray(on_black(grey)), black, atol=1e-4)
    np.testing.assert_allclose(np.asarray(on_black(white)), black, atol=1e-4)
    kw = dict(goal_shape=(50, 50, 3), z_dim=2, hidden=16)
    plain, fg = VAEGoalEncoder(**kw), VAEGoalEncoder(foreground=True, **kw)
    params = plain.init(jax.random.PRNGKey(0), grey)

    @jax.jit
    def outputs(params, grey, white, key):  # each encoder's codes of both, and fg's recon terms
        codes = {name: (enc.apply(params, grey), enc.apply(params, white)) for name, enc in (("plain", plain), ("fg", fg))}
        recon = [fg.apply(params, goal, key, method="loss")[1]["vae_recon"] for goal in (grey, white)]
        return codes, recon

    codes, (recon_g, recon_w) = jax.tree_util.tree_map(np.asarray, outputs(params, grey, white, jax.random.PRNGKey(1)))
    gap = lambda name: float(np.abs(codes[name][0] - codes[name][1]).max())  # noqa: E731
    spread = float(np.abs(codes["fg"][0] - codes["fg"][0][::-1]).max())
    assert spread > 1e-3
    assert gap("fg") < 1e-3 * spread  # grey and white goals encode alike ...
    assert gap("plain") > 0.3 * spread  # ... which the plain encoder does not do
    # the reconstruction target is the re-composited picture too
    np.testing.assert_allclose(float(recon_g), float(recon_w), rtol=1e-4)


def test_vae_batch_takes_dis_loss_on_the_first_goals_only():
    goal = np.asarray(jax.random.uniform(jax.random.PRNGKey(0), (8, 2))) * np.float32(10.0)
    params = _enc().init(jax.random.PRNGKey(1), goal)
    key = jax.random.PRNGKey(2)

    @jax.jit
    def losses(params, goal, key):
        return [enc.apply(params, g, key, method="loss")[0]
                for enc, g in ((_enc(loss_batch=3), goal), (_enc(), goal[:3]), (_enc(), goal))]

    part, first, whole = losses(params, goal, key)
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


@jax.jit
def _pictures_on(background):  # the four combinations on a plain background [3] (one compile for all)
    from envs.colour_shape import shape_image

    return jax.vmap(lambda c: shape_image(c, background))(jnp.arange(4))


def _colour_shape_pictures(background):
    from envs.colour_shape import BACKGROUNDS

    return np.asarray(_pictures_on(np.asarray(BACKGROUNDS[background], np.float32)))  # rc, rs, bc, bs


def test_factorised_encoder_halves_see_only_colour_or_only_shape():
    grey, white = _colour_shape_pictures("grey"), _colour_shape_pictures("white")
    kw = dict(goal_shape=(50, 50, 3), z_dim=4, hidden=16)
    fac, plain = VAEGoalEncoder(factorised=True, **kw), VAEGoalEncoder(foreground=True, **kw)

    @jax.jit
    def codes(key, grey, white):
        fac_params, plain_params = fac.init(key, grey), plain.init(key, grey)
        return fac.apply(fac_params, grey), fac.apply(fac_params, white), plain.apply(plain_params, grey)

    z, zw, zp = map(np.asarray, codes(jax.random.PRNGKey(0), grey, white))
    colour, shape = z[:, :2], z[:, 2:]
    # combos 0..3 = red circle, red square, blue circle, blue square
    spread = lambda a, b: float(np.abs(a - b).max())
    assert spread(colour[0], colour[2]) > 1e-3 and spread(shape[0], shape[1]) > 1e-3
    assert spread(colour[0], colour[1]) < 1e-3 * spread(colour[0], colour[2])  # same colour, other shape
    assert spread(colour[2], colour[3]) < 1e-3 * spread(colour[0], colour[2])
    assert spread(shape[0], shape[2]) < 1e-3 * spread(shape[0], shape[1])  # same shape, other colour
    assert spread(shape[1], shape[3]) < 1e-3 * spread(shape[0], shape[1])
    assert spread(zw, z) < 1e-3 * spread(shape[0], shape[1])  # background-invariant
    # the unfactorised encoder mixes the two: its first half moves with the shape, its second with the colour
    assert spread(zp[0, :2], zp[1, :2]) > 0.1 * spread(zp[0, :2], zp[2, :2])
    assert spread(zp[0, 2:], zp[2, 2:]) > 0.1 * spread(zp[0, 2:], zp[1, 2:])


def test_factorised_encoder_and_factor_mask_compose_a_held_out_combination():
    """E (Dis_loss) and an object attention with the factor mask, trained to attend the goal's
    object for the three trained combinations on grey, attend the blue circle given its white picture."""
    import optax
    from envs.colour_shape import ColourShapeNav, combo_code
    from gpim_jax.networks import attend_objects

    env = ColourShapeNav()
    rows = env.goal_factor_mask("image")
    mask = np.asarray([rows[0], rows[0], rows[1], rows[1]])  # z_dim 4: two dims per factor
    feats = np.asarray(jax.jit(jax.vmap(combo_code))(np.arange(4)))  # one object of each combination
    offsets = np.eye(4, dtype=np.float32)  # pooled offset = the attention weights
    enc = VAEGoalEncoder(goal_shape=(50, 50, 3), z_dim=4, hidden=32, factorised=True)
    grey = _colour_shape_pictures("grey")
    train = np.array([0, 1, 3])  # the blue circle (2) is held out
    params = jax.jit(lambda k_enc, k_A: {"enc": enc.init(k_enc, grey), "A": 0.1 * jax.random.normal(k_A, (4, 4)),
                                         "b": jnp.zeros(4)})(jax.random.PRNGKey(0), jax.random.PRNGKey(1))

    def attention(p, pictures):
        z = enc.apply(p["enc"], pictures)
        return jax.vmap(lambda g: attend_objects(g, offsets, feats, p["A"], p["b"], mask)[1])(z)

    def loss(p, key):
        w = attention(p, grey[train])
        dis, _ = enc.apply(p["enc"], grey[train], key, method="loss")
        return -jnp.log(w[jnp.arange(3), train] + 1e-9).mean() + 1e-3 * dis

    opt = optax.adam(3e-3)

    @jax.jit
    def fit(params):
        def step(carry, key):
            p, s = carry
            g = jax.grad(loss)(p, key)
            u, s = opt.update(g, s)
            return (optax.apply_updates(p, u), s), None

        (p, _), _ = jax.lax.scan(step, (params, opt.init(params)), jax.random.split(jax.random.PRNGKey(2), 400))
        return p

    params = fit(params)
    w_train, w_held = map(np.asarray, jax.jit(lambda p, a, b: (attention(p, a), attention(p, b)))(
        params, grey[train], _colour_shape_pictures("white")[2:3]))
    assert np.all(w_train[np.arange(3), train] > 0.9)
    w_held = w_held[0]
    assert int(np.argmax(w_held)) == 2 and w_held[2] > 0.5, w_held


def test_factorised_is_checked_before_any_compile_and_threads_the_factor_mask():
    from envs import make_env
    from envs.colour_shape import ColourShapeNav
    from gpim_jax.config import ConfigError, GPIMConfig
    from gpim_jax.train_step import GPIM

    with pytest.raises(ConfigError, match="z_dim must be even"):
        EncoderConfig(kind="vae", factorised=True, z_dim=3)
    with pytest.raises(ConfigError, match="factorised needs image goals"):
        GPIM(GPIMConfig(env="colour_shape", encoder=EncoderConfig(kind="vae", factorised=True)), make_env("colour_shape"))
    att = SACConfig(theta_object_attention=True)
    cfg = GPIMConfig(env="colour_shape", goal_render="image", sac=att,
                     encoder=EncoderConfig(kind="vae", factorised=True, z_dim=4))
    g = GPIM(cfg, make_env("colour_shape"))
    assert g.theta_sac.encoder.factorised
    assert g.theta_sac.goal_mask == ((1, 1, 0, 0), (1, 1, 0, 0), (0, 0, 1, 1), (0, 0, 1, 1))
    assert g.mu_sac.goal_mask is None
    plain = GPIM(GPIMConfig(env="colour_shape", goal_render="image", sac=att, encoder=EncoderConfig(kind="vae")),
                 make_env("colour_shape"))
    assert plain.theta_sac.goal_mask is None  # an unfactorised z has no factors to match

    class NoFactors(ColourShapeNav):
        def goal_factor_mask(self, render_mode):
            return None

    with pytest.raises(ConfigError, match="goal_factor_mask"):
        GPIM(cfg, NoFactors())
