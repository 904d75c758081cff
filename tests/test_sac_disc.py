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
    state = jax.jit(sac.init)(jax.random.PRNGKey(0), Obs(state=np.zeros((1, 1), np.float32), goal=np.zeros((1, 0), np.float32)))
    probe = np.linspace(-0.7, 0.7, 15, dtype=np.float32)[:, None]
    probe_obs = Obs(state=probe, goal=np.zeros((15, 0), np.float32))
    feat, act = np.array([[0.3], [0.3]], np.float32), np.array([[0.3], [-0.7]], np.float32)

    @jax.jit
    def probes(params):  # the deterministic actions at the probes, and Q at (feat, act)
        return (sac.act(params, probe_obs, jax.random.PRNGKey(1), deterministic=True),
                sac.critic.apply(params["critic"], feat, act).mean(0))

    def err(st):
        return float(np.abs(np.asarray(probes(st.params)[0]) - probe).mean())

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
    q = probes(state.params)[1]
    np.testing.assert_allclose(np.asarray(q), [0.0, -4.0], atol=0.4)


def test_sac_learned_alpha_moves_towards_target_entropy():
    sac = SAC(SACConfig(hidden=32, alpha=1.0, learn_alpha=True, lr=1e-2, batch_size=64), action_size=1)
    state = sac.init(jax.random.PRNGKey(0), Obs(state=np.zeros((1, 1), np.float32), goal=np.zeros((1, 0), np.float32)))
    state, m = jax.jit(lambda st, kb, ku: sac.update(st, _bandit_batch(kb, 64), ku))(
        state, jax.random.PRNGKey(3), jax.random.PRNGKey(4))
    # a near-uniform initial policy has entropy above the target -1: α must decrease
    assert float(m["alpha"]) < 1.0


def test_discriminator_reward_is_log_softmax_minus_log_prior():
    K = 5
    disc = Discriminator(DiscConfig(hidden=16), K, view_low=(0.0, 0.0), view_high=(10.0, 10.0))
    st = disc.init(jax.random.PRNGKey(0))

    @jax.jit
    def rewards(params, k_views, k_skills):  # (reward, the one by hand, Σ_k q(k|view))
        views = jax.random.uniform(k_views, (32, 2)) * 10
        skills = jax.random.randint(k_skills, (32,), 0, K)
        logits = disc.net.apply(params, views / 5.0 - 1.0)
        want = jax.nn.log_softmax(logits)[jnp.arange(32), skills] - jnp.log(1.0 / K)
        all_r = jnp.stack([disc.reward(params, views, jnp.full((32,), k)) for k in range(K)], -1)
        return disc.reward(params, views, skills), want, jnp.exp(all_r - jnp.log(K)).sum(-1)

    got, want, total = map(np.asarray, rewards(st.params, jax.random.PRNGKey(1), jax.random.PRNGKey(2)))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    # rewards over all skills: log q sums (in prob space) to one
    np.testing.assert_allclose(total, 1.0, rtol=1e-5)


def test_discriminator_loss_and_gradient_are_minus_log_q_at_the_skill():
    """q_φ's loss reads log q_e(ω|view) through a one-hot mask; it must equal −mean log q_e(ω|view)
    read by index, its gradient too, for one member, an ensemble and with a mask of views."""
    K, n = 6, 40
    views = jax.random.uniform(jax.random.PRNGKey(1), (n, 2)) * 10
    skills = jax.random.randint(jax.random.PRNGKey(2), (n,), 0, K)
    informative = lambda v: v[..., 0] > 4.0  # noqa: E731
    for cfg, inf in ((DiscConfig(hidden=16), None), (DiscConfig(hidden=16, ensemble=3), None),
                     (DiscConfig(hidden=16, goalless_log_q=-3.0), informative)):
        disc = Discriminator(cfg, K, (0.0, 0.0), (10.0, 10.0), informative=inf)
        params = disc.init(jax.random.PRNGKey(0)).params

        def by_index(p):
            member = disc.member_log_probs(p, views)  # [E, n, K]
            logq = member[:, jnp.arange(n), skills].mean(0)
            w = jnp.ones(n) if inf is None else inf(views).astype(jnp.float32)
            return -(w * logq).sum() / jnp.maximum(w.sum(), 1.0)

        loss = lambda p: disc.loss(p, views, skills)[0]  # noqa: E731
        (got, g_got), (want, g_want) = jax.jit(lambda p: (jax.value_and_grad(loss)(p),
                                                          jax.value_and_grad(by_index)(p)))(params)
        np.testing.assert_allclose(got, want, rtol=1e-6)
        assert float(got) > 0.5  # an untrained q_φ over 6 skills: about log 6
        for a, b in zip(jax.tree_util.tree_leaves(g_got), jax.tree_util.tree_leaves(g_want)):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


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
    assert float(np.asarray(m["disc_accuracy"])[-20:].mean()) > 0.97
    r = jax.jit(disc.reward)(st.params, centres, np.arange(K))
    assert np.all(np.asarray(r) > np.log(K) - 0.1)  # log q ≈ 0 at each skill's centre


def test_log_q_floor_bounds_the_reward_from_below():
    from gpim_jax.config import DiscConfig
    from gpim_jax.discriminator import Discriminator

    views = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0)
    skill = np.arange(64) % 8
    free = Discriminator(DiscConfig(hidden=16), 8, (0.0, 0.0), (10.0, 10.0))
    floored = Discriminator(DiscConfig(hidden=16, log_q_floor=-2.0), 8, (0.0, 0.0), (10.0, 10.0))
    params = free.init(jax.random.PRNGKey(0)).params

    @jax.jit
    def rewards(params, views, skill):
        # a sharp q: scale the last layer so that some log q fall far below -2
        params = jax.tree_util.tree_map(lambda x: 30.0 * x, params)
        return free.reward(params, views, skill), floored.reward(params, views, skill)

    r_free, r_floor = map(np.asarray, rewards(params, views, skill))
    assert (r_free < -2.0 + np.log(8)).any()
    np.testing.assert_allclose(r_floor, np.maximum(r_free, -2.0 + np.log(8)), rtol=1e-5, atol=1e-5)


def test_goalless_views_get_a_fixed_reward_and_no_discriminator_gradient():
    """With ``goalless_log_q`` q_φ neither scores nor trains on views that render no goal."""
    informative = lambda v: v[..., 0] < 5.0  # left half carries a skill, right half none
    masked = Discriminator(DiscConfig(hidden=16, goalless_log_q=-3.0), 4, (0.0, 0.0), (10.0, 10.0), informative=informative)
    plain = Discriminator(DiscConfig(hidden=16), 4, (0.0, 0.0), (10.0, 10.0),
                          informative=informative)
    st = masked.init(jax.random.PRNGKey(0))
    views = np.asarray(jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0))
    skill = np.arange(64) % 4
    keep = np.asarray(informative(views))
    assert 0 < keep.sum() < 64

    @jax.jit
    def run(params, views, skill, views_kept, skill_kept, views_right, skill_right, off, on):  # (one program)
        return dict(
            r_m=masked.reward(params, views, skill), r_p=plain.reward(params, views, skill),
            loss_m=masked.loss(params, views, skill)[0], loss_kept=plain.loss(params, views_kept, skill_kept)[0],
            g_right=jax.grad(lambda p: masked.loss(p, views_right, skill_right)[0])(params),
            r_off=masked.reward(params, views, skill, goalless_on=off), r_on=masked.reward(params, views, skill, goalless_on=on),
            loss_off=masked.loss(params, views, skill, off)[0], loss_plain=plain.loss(params, views, skill)[0])

    out = jax.tree_util.tree_map(np.asarray, run(st.params, views, skill, views[keep], skill[keep], views[~keep], skill[~keep],
                                                 np.asarray(False), np.asarray(True)))
    r_m, r_p = out["r_m"], out["r_p"]
    np.testing.assert_allclose(r_m[~keep], -3.0 + np.log(4), rtol=1e-6)
    np.testing.assert_allclose(r_m[keep], r_p[keep], rtol=1e-6)
    # the loss is the mean over the informative views only; the others do not move q_φ
    np.testing.assert_allclose(float(out["loss_m"]), float(out["loss_kept"]), rtol=1e-6)
    assert all(float(np.abs(g).max()) == 0.0 for g in jax.tree_util.tree_leaves(out["g_right"]))
    # goalless_on (disc.goalless_after): while off, every view is scored and trained on as by q_φ
    # alone; once on, as above
    np.testing.assert_allclose(out["r_off"], r_p, rtol=1e-6)
    np.testing.assert_allclose(out["r_on"], r_m, rtol=1e-6)
    np.testing.assert_allclose(float(out["loss_off"]), float(out["loss_plain"]), rtol=1e-6)


def test_posterior_reward_known_values_gibbs_and_reduction_to_the_skill_reward():
    """theta_reward "posterior": Σ_ω q(ω|goal view)·[log q(ω|view) + log K]. By hand; never higher
    at another view than at the goal's own (cross-entropy ≥ entropy); equal to the skill reward
    where q(·|goal view) is one-hot; floor and goalless score as in ``reward``; the weights carry
    no gradient."""
    from gpim_jax.config import DiscConfig
    from gpim_jax.discriminator import Discriminator

    K = 4
    disc = Discriminator(DiscConfig(hidden=16), K, (0.0, 0.0), (10.0, 10.0))
    init_params = disc.init(jax.random.PRNGKey(0)).params
    views = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=0.0, maxval=10.0)
    goals = jax.random.uniform(jax.random.PRNGKey(2), (64, 2), minval=0.0, maxval=10.0)
    informative = lambda v: v[..., 0] < 5.0  # noqa: E731
    fl = Discriminator(DiscConfig(hidden=16, log_q_floor=-1.0, goalless_log_q=-3.0), K, (0.0, 0.0), (10.0, 10.0),
                       informative=informative)

    @jax.jit
    def run(init_params, views, goals):  # every quantity below, in one program
        params = jax.tree_util.tree_map(lambda x: 3.0 * x, init_params)
        # a one-hot posterior: the skill reward of its skill (sharpen q by scaling the logits' layer)
        sharp = jax.tree_util.tree_map(lambda x: 40.0 * x, params)
        skill = jnp.argmax(disc.log_probs(sharp, goals), -1)
        w = jnp.exp(disc.log_probs(params, goals))
        return dict(
            lp_v=disc.log_probs(params, views), lp_g=disc.log_probs(params, goals),
            got=disc.posterior_reward(params, views, goals),
            cross=jax.vmap(lambda g: disc.posterior_reward(params, views, jnp.broadcast_to(g, views.shape)))(goals),
            own=disc.posterior_reward(params, goals, goals),
            sharp_lp_g=disc.log_probs(sharp, goals), sharp_lp_v=disc.log_probs(sharp, views),
            sharp_post=disc.posterior_reward(sharp, views, goals), sharp_skill_r=disc.reward(sharp, views, skill),
            r=fl.posterior_reward(sharp, views, goals),
            # the weights are constants: the gradient is that of Σ w·log q(·|view) with w held fixed
            g1=jax.grad(lambda p: disc.posterior_reward(p, views, goals).sum())(params),
            g2=jax.grad(lambda p: (w * disc.log_probs(p, views)).sum())(params))

    out = jax.tree_util.tree_map(np.asarray, run(init_params, views, goals))
    lp_v, lp_g = out["lp_v"], out["lp_g"]
    want = (np.exp(lp_g) * lp_v).sum(-1) + np.log(K)
    got = out["got"]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    # Gibbs: for every goal, the goal's own view scores at least as high as any of the 64 views
    cross, own = out["cross"], out["own"]
    assert (cross <= own[:, None] + 1e-5).all() and (cross < own[:, None] - 1e-2).any()
    # a one-hot posterior: the skill reward of its skill
    assert float(np.exp(out["sharp_lp_g"]).max(-1).min()) > 0.999
    np.testing.assert_allclose(out["sharp_post"], out["sharp_skill_r"], rtol=1e-3, atol=1e-2)
    # the floor bounds it below; views at no goal get the goalless score
    r = out["r"]
    keep = np.asarray(informative(np.asarray(views)))
    want = (np.exp(out["sharp_lp_g"]) * np.maximum(out["sharp_lp_v"], -1.0)).sum(-1) + np.log(K)
    np.testing.assert_allclose(r[keep], want[keep], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(r[~keep], -3.0 + np.log(K), rtol=1e-6)
    # the weights are constants: the gradient is that of Σ w·log q(·|view) with w held fixed
    g1, g2 = out["g1"], out["g2"]
    for a, b in zip(jax.tree_util.tree_leaves(g1), jax.tree_util.tree_leaves(g2)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)


def test_target_bound_clips_the_critic_target():
    """``sac.target_bound`` B: the critic regresses on clip(r + γ V(s'), −B, B), so a reward far
    above B gives the loss against B exactly, and Q learnt on it settles at B, not at r/(1−γ)."""
    n = 64
    s = jax.random.uniform(jax.random.PRNGKey(0), (n, 1), minval=-1.0, maxval=1.0)
    a = jax.random.uniform(jax.random.PRNGKey(1), (n, 1), minval=-1.0, maxval=1.0)
    batch = Transition(obs=Obs(state=s, goal=np.zeros((n, 0), np.float32)), action=a, reward=np.full((n,), 100.0, np.float32),
                       discount=np.ones((n,), np.float32), next_obs=Obs(state=s, goal=None))
    obs0 = Obs(state=np.zeros((1, 1), np.float32), goal=np.zeros((1, 0), np.float32))
    bound = SAC(SACConfig(hidden=32, lr=3e-3, alpha=0.01, batch_size=n, target_bound=5.0), action_size=1)
    free = SAC(SACConfig(hidden=32, lr=3e-3, alpha=0.01, batch_size=n), action_size=1)
    st = bound.init(jax.random.PRNGKey(2), obs0)
    q0, (_, m) = jax.jit(lambda st, batch, key: (bound.q_values(st.params["critic"], batch.obs.state, batch.action),
                                                 bound.update(st, batch, key)))(st, batch, jax.random.PRNGKey(3))
    q0 = np.asarray(q0)  # [2, n]; goal features are empty
    np.testing.assert_allclose(float(m["critic_loss"]), float(0.5 * np.mean(np.sum((q0 - 5.0) ** 2, 0))), rtol=1e-5)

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
