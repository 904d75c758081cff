import jax
import jax.numpy as jnp
import numpy as np

from gpim_jax.config import DiscConfig, SACConfig
from gpim_jax.discriminator import Discriminator
from gpim_jax.sac import SAC, Obs, Transition


def _bandit_batch(key, n):
    """Contextual bandit: s ~ U(-0.8, 0.8), a ~ U(-1, 1), r = -4 (a - s)^2 (one step, γ irrelevant)."""
    ks, ka = jax.random.split(key)
    s = jax.random.uniform(ks, (n, 1), minval=-0.8, maxval=0.8)
    a = jax.random.uniform(ka, (n, 1), minval=-1.0, maxval=1.0)
    r = -4.0 * (a - s)[:, 0] ** 2
    obs = Obs(state=s, goal=jnp.zeros((n, 0)))
    return Transition(obs=obs, action=a, reward=r, discount=jnp.zeros((n,)), next_obs=Obs(state=s, goal=None))


def test_sac_learns_contextual_bandit():
    sac = SAC(SACConfig(hidden=64, lr=3e-3, alpha=0.01, batch_size=128), action_size=1)
    state = sac.init(jax.random.PRNGKey(0), Obs(state=jnp.zeros((1, 1)), goal=jnp.zeros((1, 0))))
    probe = jnp.linspace(-0.7, 0.7, 15)[:, None]
    probe_obs = Obs(state=probe, goal=jnp.zeros((15, 0)))

    def err(st):
        a = sac.act(st.params, probe_obs, jax.random.PRNGKey(1), deterministic=True)
        return float(jnp.abs(a - probe).mean())

    @jax.jit
    def train(state, key):
        def body(st, k):
            kb, ku = jax.random.split(k)
            return sac.update(st, _bandit_batch(kb, 128), ku)

        return jax.lax.scan(body, state, jax.random.split(key, 600))

    before = err(state)
    state, metrics = train(state, jax.random.PRNGKey(2))
    after = err(state)
    assert before > 0.2
    assert after < 0.08, (before, after)
    assert int(state.steps) == 600
    assert np.all(np.isfinite(np.asarray(metrics["critic_loss"])))
    # the critic fits r(s, a): Q(0.3, 0.3) ≈ 0 and Q(0.3, -0.7) ≈ -4
    feat = jnp.array([[0.3], [0.3]])
    q = sac.critic.apply(state.params["critic"], feat, jnp.array([[0.3], [-0.7]])).mean(0)
    np.testing.assert_allclose(np.asarray(q), [0.0, -4.0], atol=0.4)


def test_sac_learned_alpha_moves_towards_target_entropy():
    sac = SAC(SACConfig(hidden=32, alpha=1.0, learn_alpha=True, lr=1e-2, batch_size=64), action_size=1)
    state = sac.init(jax.random.PRNGKey(0), Obs(state=jnp.zeros((1, 1)), goal=jnp.zeros((1, 0))))
    state, m = jax.jit(sac.update)(state, _bandit_batch(jax.random.PRNGKey(3), 64), jax.random.PRNGKey(4))
    # a near-uniform initial policy has entropy above the target -1: α must decrease
    assert float(m["alpha"]) < 1.0


def test_discriminator_reward_is_log_softmax_minus_log_prior():
    K = 5
    disc = Discriminator(DiscConfig(hidden=16), K, view_low=(0.0, 0.0), view_high=(10.0, 10.0))
    st = disc.init(jax.random.PRNGKey(0))
    views = jax.random.uniform(jax.random.PRNGKey(1), (32, 2)) * 10
    skills = jax.random.randint(jax.random.PRNGKey(2), (32,), 0, K)
    logits = disc.net.apply(st.params, views / 5.0 - 1.0)
    want = jax.nn.log_softmax(logits)[jnp.arange(32), skills] - jnp.log(1.0 / K)
    np.testing.assert_allclose(np.asarray(disc.reward(st.params, views, skills)), np.asarray(want), rtol=1e-5, atol=1e-5)
    # rewards over all skills: log q sums (in prob space) to one
    all_r = jnp.stack([disc.reward(st.params, views, jnp.full((32,), k)) for k in range(K)], -1)
    np.testing.assert_allclose(np.asarray(jnp.exp(all_r - jnp.log(K)).sum(-1)), 1.0, rtol=1e-5)


def test_discriminator_learns_to_separate_skills():
    K = 4
    disc = Discriminator(DiscConfig(hidden=32, lr=1e-2), K, view_low=(0.0, 0.0), view_high=(10.0, 10.0))
    centres = jnp.array([[2.0, 2.0], [8.0, 2.0], [2.0, 8.0], [8.0, 8.0]])

    @jax.jit
    def fit(st):
        def body(st, k):
            ks, kn = jax.random.split(k)
            skill = jax.random.randint(ks, (64,), 0, K)
            view = centres[skill] + 0.5 * jax.random.normal(kn, (64, 2))
            st, m = disc.update(st, view, skill)
            return st, m

        return jax.lax.scan(body, st, jax.random.split(jax.random.PRNGKey(5), 300))

    st, m = fit(disc.init(jax.random.PRNGKey(0)))
    assert float(m["disc_accuracy"][-20:].mean()) > 0.97
    r = disc.reward(st.params, centres, jnp.arange(K))
    assert np.all(np.asarray(r) > np.log(K) - 0.1)  # log q ≈ 0 at each skill's centre


def test_log_q_floor_bounds_the_reward_from_below():
    from gpim_jax.config import DiscConfig
    from gpim_jax.discriminator import Discriminator

    views = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0)
    skill = jnp.arange(64) % 8
    free = Discriminator(DiscConfig(hidden=16), 8, (0.0, 0.0), (10.0, 10.0))
    floored = Discriminator(DiscConfig(hidden=16, log_q_floor=-2.0), 8, (0.0, 0.0), (10.0, 10.0))
    params = free.init(jax.random.PRNGKey(0)).params
    # a sharp q: scale the last layer so that some log q fall far below -2
    params = jax.tree_util.tree_map(lambda x: 30.0 * x, params)
    r_free = np.asarray(free.reward(params, views, skill))
    r_floor = np.asarray(floored.reward(params, views, skill))
    assert (r_free < -2.0 + np.log(8)).any()
    np.testing.assert_allclose(r_floor, np.maximum(r_free, -2.0 + np.log(8)), rtol=1e-5, atol=1e-5)


def test_goalless_views_get_a_fixed_reward_and_no_discriminator_gradient():
    """With ``goalless_log_q`` q_φ neither scores nor trains on views that render no goal."""
    informative = lambda v: v[..., 0] < 5.0  # left half carries a skill, right half none
    masked = Discriminator(DiscConfig(hidden=16, goalless_log_q=-3.0), 4, (0.0, 0.0), (10.0, 10.0), informative=informative)
    plain = Discriminator(DiscConfig(hidden=16), 4, (0.0, 0.0), (10.0, 10.0),
                          informative=informative)
    st = masked.init(jax.random.PRNGKey(0))
    views = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0)
    skill = jnp.arange(64) % 4
    keep = np.asarray(informative(views))
    assert 0 < keep.sum() < 64
    r_m, r_p = np.asarray(masked.reward(st.params, views, skill)), np.asarray(plain.reward(st.params, views, skill))
    np.testing.assert_allclose(r_m[~keep], -3.0 + np.log(4), rtol=1e-6)
    np.testing.assert_allclose(r_m[keep], r_p[keep], rtol=1e-6)
    # the loss is the mean over the informative views only; the others do not move q_φ
    loss_m, _ = masked.loss(st.params, views, skill)
    loss_kept, _ = plain.loss(st.params, views[keep], skill[keep])
    np.testing.assert_allclose(float(loss_m), float(loss_kept), rtol=1e-6)
    g_right = jax.grad(lambda p: masked.loss(p, views[~keep], skill[~keep])[0])(st.params)
    assert all(float(jnp.abs(g).max()) == 0.0 for g in jax.tree_util.tree_leaves(g_right))
    # goalless_on (disc.goalless_after): while off, every view is scored and trained on as by q_φ
    # alone; once on, as above
    off, on = jnp.asarray(False), jnp.asarray(True)
    np.testing.assert_allclose(np.asarray(masked.reward(st.params, views, skill, goalless_on=off)), r_p, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(masked.reward(st.params, views, skill, goalless_on=on)), r_m, rtol=1e-6)
    np.testing.assert_allclose(float(masked.loss(st.params, views, skill, off)[0]),
                               float(plain.loss(st.params, views, skill)[0]), rtol=1e-6)


def test_posterior_reward_known_values_gibbs_and_reduction_to_the_skill_reward():
    """theta_reward "posterior": Σ_ω q(ω|goal view)·[log q(ω|view) + log K]. By hand; never higher
    at another view than at the goal's own (cross-entropy ≥ entropy); equal to the skill reward
    where q(·|goal view) is one-hot; floor and goalless score as in ``reward``; the weights carry
    no gradient."""
    from gpim_jax.config import DiscConfig
    from gpim_jax.discriminator import Discriminator

    K = 4
    disc = Discriminator(DiscConfig(hidden=16), K, (0.0, 0.0), (10.0, 10.0))
    params = jax.tree_util.tree_map(lambda x: 3.0 * x, disc.init(jax.random.PRNGKey(0)).params)
    views = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0)
    goals = jax.random.uniform(jax.random.PRNGKey(2), (64, 2), minval=0.0, maxval=10.0)
    lp_v, lp_g = np.asarray(disc.log_probs(params, views)), np.asarray(disc.log_probs(params, goals))
    want = (np.exp(lp_g) * lp_v).sum(-1) + np.log(K)
    got = np.asarray(disc.posterior_reward(params, views, goals))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    # Gibbs: for every goal, the goal's own view scores at least as high as any of the 64 views
    cross = np.asarray(jax.vmap(lambda g: disc.posterior_reward(params, views, jnp.broadcast_to(g, views.shape)))(goals))
    own = np.asarray(disc.posterior_reward(params, goals, goals))
    assert (cross <= own[:, None] + 1e-5).all() and (cross < own[:, None] - 1e-2).any()
    # a one-hot posterior: the skill reward of its skill (sharpen q by scaling the logits' layer)
    sharp = jax.tree_util.tree_map(lambda x: 40.0 * x, params)
    skill = jnp.argmax(disc.log_probs(sharp, goals), -1)
    assert float(jnp.exp(disc.log_probs(sharp, goals)).max(-1).min()) > 0.999
    np.testing.assert_allclose(np.asarray(disc.posterior_reward(sharp, views, goals)),
                               np.asarray(disc.reward(sharp, views, skill)), rtol=1e-3, atol=1e-2)
    # the floor bounds it below; views at no goal get the goalless score
    informative = lambda v: v[..., 0] < 5.0  # noqa: E731
    fl = Discriminator(DiscConfig(hidden=16, log_q_floor=-1.0, goalless_log_q=-3.0), K, (0.0, 0.0), (10.0, 10.0),
                       informative=informative)
    r = np.asarray(fl.posterior_reward(sharp, views, goals))
    keep = np.asarray(informative(views))
    want = (np.exp(np.asarray(disc.log_probs(sharp, goals))) * np.maximum(np.asarray(disc.log_probs(sharp, views)), -1.0)).sum(-1) + np.log(K)
    np.testing.assert_allclose(r[keep], want[keep], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(r[~keep], -3.0 + np.log(K), rtol=1e-6)
    # the weights are constants: the gradient is that of Σ w·log q(·|view) with w held fixed
    w = jnp.exp(disc.log_probs(params, goals))
    g1 = jax.grad(lambda p: disc.posterior_reward(p, views, goals).sum())(params)
    g2 = jax.grad(lambda p: (w * disc.log_probs(p, views)).sum())(params)
    for a, b in zip(jax.tree_util.tree_leaves(g1), jax.tree_util.tree_leaves(g2)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)


def test_target_bound_clips_the_critic_target():
    """``sac.target_bound`` B: the critic regresses on clip(r + γ V(s'), −B, B), so a reward far
    above B gives the loss against B exactly, and Q learnt on it settles at B, not at r/(1−γ)."""
    n = 64
    s = jax.random.uniform(jax.random.PRNGKey(0), (n, 1), minval=-1.0, maxval=1.0)
    a = jax.random.uniform(jax.random.PRNGKey(1), (n, 1), minval=-1.0, maxval=1.0)
    batch = Transition(obs=Obs(state=s, goal=jnp.zeros((n, 0))), action=a, reward=jnp.full((n,), 100.0),
                       discount=jnp.ones((n,)), next_obs=Obs(state=s, goal=None))
    obs0 = Obs(state=jnp.zeros((1, 1)), goal=jnp.zeros((1, 0)))
    bound = SAC(SACConfig(hidden=32, lr=3e-3, alpha=0.01, batch_size=n, target_bound=5.0), action_size=1)
    free = SAC(SACConfig(hidden=32, lr=3e-3, alpha=0.01, batch_size=n), action_size=1)
    st = bound.init(jax.random.PRNGKey(2), obs0)
    q0 = bound.q_values(st.params["critic"], s, a)  # [2, n]; goal features are empty
    _, m = jax.jit(bound.update)(st, batch, jax.random.PRNGKey(3))
    np.testing.assert_allclose(float(m["critic_loss"]), float(0.5 * jnp.mean(jnp.sum((q0 - 5.0) ** 2, 0))), rtol=1e-5)

    def fit(sac):
        def body(st, k):
            return sac.update(st, batch, k)

        st, m = jax.jit(lambda s0: jax.lax.scan(body, s0, jax.random.split(jax.random.PRNGKey(4), 400)))(
            sac.init(jax.random.PRNGKey(2), obs0))
        return float(m["q"][-1])

    q_bound, q_free = fit(bound), fit(free)
    assert 4.5 < q_bound < 5.5, q_bound
    assert q_free > 50.0, q_free


def test_new_options_reject_bad_values():
    import pytest

    from gpim_jax.config import ConfigError, GPIMConfig, with_overrides

    with pytest.raises(ConfigError, match="sac.target_bound must be > 0"):
        with_overrides(GPIMConfig(), {"sac": {"target_bound": 0.0}})
    with pytest.raises(ConfigError, match="disc.goalless_after and disc.goalless_stagger need disc.goalless_log_q"):
        with_overrides(GPIMConfig(), {"disc": {"goalless_after": 1000}})
    with pytest.raises(ConfigError, match="disc.goalless_after must be >= 0"):
        with_overrides(GPIMConfig(), {"disc": {"goalless_log_q": -5.0, "goalless_after": -1}})


def test_merge_overrides_equals_applying_both_in_turn():
    from gpim_jax.config import GPIMConfig, merge_overrides, with_overrides

    first = {"num_skills": 4, "sac": {"alpha": 0.05, "hidden": 64}, "encoder": {"kind": "vae", "vae_batch": 32}}
    then = {"seed": 2, "num_skills": 6, "sac": {"hidden": 32}}
    merged = merge_overrides(first, then)
    assert merged == {"num_skills": 6, "seed": 2, "sac": {"alpha": 0.05, "hidden": 32},
                      "encoder": {"kind": "vae", "vae_batch": 32}}
    assert first["sac"] == {"alpha": 0.05, "hidden": 64}  # inputs untouched
    base = GPIMConfig()
    assert with_overrides(base, merged) == with_overrides(with_overrides(base, first), then)


def test_sweep_variant_keeps_the_common_sub_config_fields():
    from experiments.sweep import undotted
    from gpim_jax.config import GPIMConfig, merge_overrides, with_overrides

    common, variant = {"sac": {"alpha": 0.1}}, {"sac.hidden": 32, "seed": 3}
    cfg = with_overrides(GPIMConfig(), merge_overrides(undotted(common), undotted(variant)))
    assert (cfg.sac.alpha, cfg.sac.hidden, cfg.seed) == (0.1, 32, 3)
