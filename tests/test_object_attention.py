"""sac.object_attention: the goal enters the actor and critics only through an attention over the
env's object slots (networks.ObjectAttention)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import env_from_config, make_env
from envs.colour_shape import ColourShapeNav, combo_index
from gpim_jax.config import ConfigError, SACConfig, preset, with_overrides
from gpim_jax.networks import attend_objects
from gpim_jax.sac import SAC, DiscreteSAC, Obs
from gpim_jax.train_step import GPIM

ON = {"sac": {"goal_linear": False, "object_attention": True}}


@pytest.fixture(scope="module")
def env():
    return make_env("colour_shape")


@functools.lru_cache(maxsize=None)
def _layout_obs(env):  # jitted (one compile per env, not one per eager op and call)
    return jax.jit(lambda agent, combos, pos: env.state_from_layout(agent, combos, pos).obs)


def _obs(env, names, pos, agent=(5.0, 5.0)):
    """The observation (a host array) of the given layout."""
    combos = np.array([combo_index(*n.split("_")) for n in names], np.int32)
    return np.asarray(_layout_obs(env)(np.asarray(agent, np.float32), combos, np.asarray(pos, np.float32)))


def _code(colour, shape):  # the goal features π_θ gets: one-hot colour ++ shape, rescaled to [-1, 1]
    g = np.zeros(4, np.float32)
    g[["red", "blue"].index(colour)] = 1.0
    g[2 + ["circle", "square"].index(shape)] = 1.0
    return 2.0 * g - 1.0


def _permute_objects(env, obs, perm):
    start, count, od, fd = env.object_slots
    end = start + count * (od + fd)
    obs = np.array(obs)  # host math
    block = obs[..., start:end].reshape(obs.shape[:-1] + (count, od + fd))[..., perm, :]
    obs[..., start:end] = block.reshape(obs.shape[:-1] + (-1,))
    return obs


def _traced_train_step(gpim, state):
    """The train step traced, not compiled (a full colour_shape step costs ~25 s of XLA on this CPU;
    test_an_object_attention_train_step_runs_and_is_finite and the theta_object_attention test
    run compiled ones): it must accept the state and return one of the same
    structure, shapes and dtypes. Returns that state's shapes."""
    new, metrics = jax.eval_shape(gpim.train_step, state)
    sig = lambda t: [(x.shape, x.dtype) for x in jax.tree_util.tree_leaves(t)]  # noqa: E731
    assert jax.tree_util.tree_structure(new) == jax.tree_util.tree_structure(state) and sig(new) == sig(state)
    assert all(m.shape == () for m in jax.tree_util.tree_leaves(metrics))
    return new


def test_env_declares_its_object_slots_and_block_mask(env):
    start, count, od, fd = env.object_slots
    assert (start, count, od, fd) == (14, 3, 2, 4) and start + count * (od + fd) == env.observation_size
    names, pos = ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]]
    obs = np.asarray(_obs(env, names, pos, agent=(5.0, 5.0)))
    objs = obs[start:].reshape(count, od + fd)
    np.testing.assert_allclose(objs[:, :2], (np.asarray(pos) - 5.0) / env.size, atol=1e-6)  # offsets
    np.testing.assert_array_equal(objs[1, 2:], [0, 1, 1, 0])  # blue, circle
    mask = np.asarray(env.goal_object_mask("code"))
    np.testing.assert_array_equal(mask, [[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]])
    assert env.goal_object_mask("image") is None
    assert make_env("nav2d").object_slots is None and make_env("nav2d").goal_object_mask("state") is None


def test_actor_and_critic_do_not_depend_on_the_order_of_the_objects(env):
    sac = SAC(SACConfig(hidden=16, object_attention=True), 2, state_size=env.observation_size,
              object_slots=env.object_slots, goal_mask=env.goal_object_mask("code"))
    obs = _obs(env, ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]])[None]
    goal = _code("blue", "circle")[None]
    params = jax.jit(sac.init)(jax.random.PRNGKey(0), Obs(obs, goal)).params
    action = np.full((1, 2), 0.3, np.float32)

    @jax.jit
    def out(o):
        f = sac.join(o, goal)
        return jnp.concatenate(sac.actor.apply(params["actor"], f), -1), sac.critic.apply(params["critic"], f, action)

    base = out(obs)
    for perm in ([1, 2, 0], [2, 1, 0]):
        for a, b in zip(base, out(_permute_objects(env, obs, np.array(perm)))):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)
    # ... while moving an object does change them: the objects are read, only not their order
    moved = _obs(env, ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [2.0, 8.0], [5.0, 6.0]])[None]
    assert np.abs(np.asarray(out(moved)[0]) - np.asarray(base[0])).max() > 1e-4


def test_the_held_out_code_attends_the_object_matching_colour_and_shape(env):
    names, pos = ["red_circle", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]]
    start, count, od, fd = env.object_slots
    objs = _obs(env, names, pos)[start:].reshape(count, od + fd)
    offsets, feats = objs[:, :od], objs[:, od:]
    mask = env.goal_object_mask("code")
    goal = _code("blue", "circle")
    gaps = []
    for scale in (1.0, 5.0, 30.0):  # a colour match term and a shape match term, growing
        pooled, w, _ = jax.jit(attend_objects)(goal, offsets, feats, scale * np.eye(4, dtype=np.float32),
                                               np.zeros(4, np.float32), mask)
        assert int(np.argmax(np.asarray(w))) == 1
        gaps.append(float(np.abs(np.asarray(pooled) - offsets[1]).max()))
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 1e-6  # pooled -> the blue circle's offset


def test_masked_entries_of_A_get_no_gradient(env):
    mask = np.asarray(env.goal_object_mask("code"), np.float32)

    @jax.jit
    def grads(key, mask):  # d total / dA with the mask and without one
        k1, k2, k3, k4 = jax.random.split(key, 4)
        goal = jax.random.normal(k1, (8, 4))
        offsets, feats = jax.random.normal(k2, (8, 3, 2)), jax.random.uniform(k3, (8, 3, 4))
        A = jax.random.normal(k4, (4, 4))

        def total(A, mask):
            pooled, _, score = attend_objects(goal, offsets, feats, A, jnp.zeros(4), mask)
            return score.sum() + pooled.sum()

        return jax.grad(total)(A, mask), jax.grad(total)(A, None)

    grad, grad_unmasked = map(np.asarray, grads(jax.random.PRNGKey(3), mask))
    np.testing.assert_array_equal(grad[mask == 0], 0.0)
    assert np.all(np.abs(grad[mask == 1]) > 0)
    assert np.all(np.abs(grad_unmasked) > 0)  # no mask: every entry learns


def test_config_errors(env):
    with pytest.raises(ConfigError, match="exclude each other"):
        SACConfig(goal_linear=True, object_attention=True)
    with pytest.raises(ConfigError, match="exclude each other"):  # the colour_shape preset has goal_linear
        with_overrides(preset("colour_shape"), {"sac": {"object_attention": True}})
    cfg = with_overrides(preset("nav2d"), {"num_envs": 4, "updates_per_step": 2, "sac": {"object_attention": True}})
    with pytest.raises(ConfigError, match="object_slots"):
        GPIM(cfg, env_from_config(cfg))
    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "fuse_updates": "on", **ON})
    with pytest.raises(ConfigError, match="object_attention"):
        GPIM(cfg, env)

    class BadMask(ColourShapeNav):
        def goal_object_mask(self, render_mode):
            return ((1.0, 1.0, 0.0),) * 4

    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, **ON})
    with pytest.raises(ConfigError, match=r"goal_object_mask\('code'\) must be \[4, 4\]"):
        GPIM(cfg, BadMask())


def test_threading_masks_and_no_fusion(env):
    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, **ON})
    g = GPIM(cfg, env)
    assert not g.fuse
    assert g.mu_sac.object_slots == g.theta_sac.object_slots == env.object_slots
    assert g.mu_sac.goal_mask is None and g.theta_sac.goal_mask == env.goal_object_mask("code")
    # image goals (a β-VAE encoder): no mask
    img = GPIM(with_overrides(cfg, {"goal_render": "image", "encoder": {"kind": "vae"}}), env)
    assert img.theta_sac.goal_mask is None and img.theta_sac.object_slots == env.object_slots


def test_an_object_attention_train_step_runs_and_is_finite(env):
    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "updates_per_step": 2,
                                                  "holdout_goals": "blue_circle", **ON})
    gpim = GPIM(cfg, env)
    state = gpim.init(jax.random.PRNGKey(0))
    state, m = jax.jit(gpim.train_step)(state)
    assert all(np.isfinite(float(v)) for v in m.values())
    for sac_state in (state.mu, state.theta):
        assert set(sac_state.params["actor"]["params"]) == {"ObjectAttention_0"}
        assert set(sac_state.params["critic"]["params"]) == {"ObjectAttention_0", "ObjectAttention_1"}
    assert state.mu.params["actor"]["params"]["ObjectAttention_0"]["A"].shape == (cfg.num_skills, 4)


def test_theta_object_attention_gives_pi_theta_alone_the_attention(env):
    """sac.theta_object_attention: π_θ's actor and critics attend over the objects (with the env's
    mask and attention_toward); π_μ keeps the preset's goal-linear heads and no toward prior."""
    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "updates_per_step": 2, "holdout_goals": "blue_circle",
                                                  "sac": {"theta_object_attention": True, "attention_toward": 10.0}})
    gpim = GPIM(cfg, env)
    assert gpim.mu_sac.config.goal_linear and not gpim.mu_sac.config.object_attention
    assert gpim.mu_sac.slots is None and gpim.mu_sac.config.attention_toward == 0.0
    assert gpim.theta_sac.slots == env.object_slots and gpim.theta_sac.goal_mask == env.goal_object_mask("code")
    assert gpim.theta_sac.config.attention_toward == 10.0 and not gpim.theta_sac.config.goal_linear
    state = gpim.init(jax.random.PRNGKey(0))
    state, m = jax.jit(gpim.train_step)(state)
    assert all(np.isfinite(float(v)) for v in m.values())
    assert set(state.theta.params["critic"]["params"]) == {"ObjectAttention_0", "ObjectAttention_1"}
    assert "ObjectAttention_0" not in state.mu.params["actor"]["params"]
    with pytest.raises(ConfigError, match="exclude each other"):
        SACConfig(object_attention=True, theta_object_attention=True)
    with pytest.raises(ConfigError, match="attention_toward needs"):
        SACConfig(attention_toward=1.0)


def test_discrete_sac_with_object_attention_is_order_invariant_and_finite():
    slots = (2, 3, 2, 4)  # agent (2), then 3 objects of offset (2) + features (4)
    sac = DiscreteSAC(SACConfig(hidden=16, object_attention=True), 5, state_size=20, object_slots=slots)

    @jax.jit
    def setup(k_state, k_init):
        state = jax.random.normal(k_state, (6, 20))
        goal = jax.nn.one_hot(jnp.arange(6) % 4, 4)
        return state, goal, sac.init(k_init, Obs(state[:1], goal[:1])).params

    state, goal, params = setup(jax.random.PRNGKey(1), jax.random.PRNGKey(0))
    state = np.asarray(state)

    @jax.jit
    def out(s):
        f = sac.join(s, goal)
        return sac.actor.apply(params["actor"], f), sac.critic.apply(params["critic"], f)

    perm = state[:, 2:].reshape(6, 3, 6)[:, [2, 0, 1]].reshape(6, 18)
    permuted = state.copy()
    permuted[:, 2:] = perm
    for a, b in zip(out(state), out(permuted)):
        assert np.all(np.isfinite(np.asarray(a)))
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)
    assert out(state)[1].shape == (2, 6, 5)


def test_attention_toward_starts_every_skill_toward_its_preferred_object(env):
    with pytest.raises(ConfigError, match="needs sac.object_attention"):
        SACConfig(attention_toward=10.0)
    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "updates_per_step": 2,
                                                  "sac": {"goal_linear": False, "object_attention": True,
                                                          "attention_toward": 10.0}})
    gpim = GPIM(cfg, env)
    state = gpim.init(jax.random.PRNGKey(0))
    actor = state.mu.params["actor"]["params"]
    assert float(actor["toward"]) == 10.0
    # the mean is the MLP's plus 10 × the pooled offset: with one object far in +x, skills move +x
    obs = _obs(env, ["red_circle", "blue_circle", "blue_square"], [[9.5, 5.0], [9.5, 1.5], [9.5, 8.5]])[None]
    obs = np.repeat(obs, 4, 0)
    mean, _ = jax.jit(lambda p, o: gpim.mu_sac.actor.apply(p, gpim.mu_sac.join(o, jax.nn.one_hot(jnp.arange(4), 4))))(
        state.mu.params["actor"], obs)
    assert np.all(np.asarray(mean[:, 0]) > 1.0)
    _traced_train_step(gpim, state)


def test_attention_hide_identity_keeps_the_per_combination_slots_out_of_the_networks(env):
    """sac.attention_hide_identity: the actor's and critics' outputs do not depend on the env's
    identity_slots (colour_shape: per-combination present flags and offsets), so the goal reaches
    them only through the attention; without it they do. π_μ's networks are not affected."""
    lo, hi = env.identity_slots
    assert (lo, hi) == (2, 14) and hi <= env.object_slots[0]
    names, pos = ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]]
    obs = _obs(env, names, pos)[None]
    # the identity slots are where the per-combination offsets are: blue circle (combo 2) at (8, 2)
    np.testing.assert_allclose(np.asarray(obs[0, lo + 2 * 3: lo + 2 * 3 + 3]), [1.0, 0.3, -0.3], atol=1e-6)
    scrambled = obs.copy()
    scrambled[..., lo:hi] = np.asarray(jax.random.normal(jax.random.PRNGKey(3), (1, hi - lo)))
    goal = _code("blue", "circle")[None]
    action = np.full((1, 2), 0.3, np.float32)
    for hide, same in ((None, False), ((lo, hi), True)):
        sac = SAC(SACConfig(hidden=16, object_attention=True, attention_toward=10.0), 2,
                  state_size=env.observation_size, object_slots=env.object_slots,
                  goal_mask=env.goal_object_mask("code"), trunk_hide=hide)

        @jax.jit
        def outs(key, obs, scrambled):  # the networks' outputs (actor ++ critic) for both observations
            params = sac.init(key, Obs(obs, goal)).params

            def out(o):
                f = sac.join(o, goal)
                return jnp.concatenate([jnp.concatenate(sac.actor.apply(params["actor"], f), -1).ravel(),
                                        sac.critic.apply(params["critic"], f, action).ravel()])

            return out(obs), out(scrambled)

        a, b = map(np.asarray, outs(jax.random.PRNGKey(0), obs, scrambled))
        diff = np.abs(a - b).max()
        assert (diff < 1e-6) if same else (diff > 1e-4), (hide, diff)
    cfg = with_overrides(preset("colour_shape"), {
        "num_envs": 4, "updates_per_step": 2, "holdout_goals": "blue_circle",
        "sac": {"theta_object_attention": True, "attention_toward": 10.0, "attention_hide_identity": True}})
    gpim = GPIM(cfg, env)
    assert gpim.theta_sac.trunk_hide == (lo, hi) and gpim.mu_sac.trunk_hide is None
    assert not gpim.mu_sac.config.attention_hide_identity
    state = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))  # (shapes only: the init traced, not run)
    state = _traced_train_step(gpim, state)
    # π_θ's state MLP reads agent (2) + pooled offset (2) (+ action for the critic): 12 inputs fewer
    kernel = state.theta.params["actor"]["params"]["ObjectAttention_0"]["MLP_0"]["Dense_0"]["kernel"]
    assert kernel.shape[0] == 2 + 2


def test_attention_hide_identity_config_errors(env):
    with pytest.raises(ConfigError, match="attention_hide_identity needs sac.object_attention"):
        SACConfig(attention_hide_identity=True)

    class NoIdentity(ColourShapeNav):
        identity_slots = None

    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "sac": {"theta_object_attention": True,
                                                                         "attention_hide_identity": True}})
    with pytest.raises(ConfigError, match="needs the env's identity_slots"):
        GPIM(cfg, NoIdentity())

    class Overlapping(ColourShapeNav):
        identity_slots = (2, 20)  # runs into the object block (from 14)

    with pytest.raises(ConfigError, match="before its object block"):
        GPIM(cfg, Overlapping())



def test_colour_shape_attention_tool_scores_what_the_networks_score(env):
    """experiments.colour_shape_attention's table entry [goal, kind] is the score π_θ's attention
    gives an object of that kind in a real observation (same features, mask and parameters)."""
    from experiments.colour_shape_attention import heads, score_tables

    cfg = with_overrides(preset("colour_shape"), {"num_envs": 4, "holdout_goals": "blue_circle",
                                                  "sac": {"theta_object_attention": True}})
    gpim = GPIM(cfg, env)
    state = gpim.init(jax.random.PRNGKey(1))
    tables = score_tables(gpim, state)
    assert set(tables) == {"goal_features", "actor/ObjectAttention_0", "critic/ObjectAttention_0",
                           "critic/ObjectAttention_1"}
    start, count, od, fd = env.object_slots
    names = ["blue_square", "red_circle", "blue_circle"]  # kinds 3, 0, 2
    obs = _obs(env, names, [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]])
    objs = obs[start:].reshape(count, od + fd)

    @jax.jit
    def scores(theta_params, objs):  # the actor's attention scores of the three objects, per goal
        h = heads(theta_params["actor"])["ObjectAttention_0"]
        out = []
        for g in range(4):
            goal = gpim.theta_sac.encode_goal(theta_params["encoder"], gpim.render(env.view_of_combo(jnp.array([g]))))
            out.append(attend_objects(goal[0], objs[:, :od], objs[:, od:], h["A"], h["b"], gpim.theta_sac.goal_mask)[2])
        return out

    for g, score in enumerate(scores(state.theta.params, objs)):
        np.testing.assert_allclose(np.asarray(score), tables["actor/ObjectAttention_0"][g, [3, 0, 2]], atol=1e-5)


def test_attention_bias_off_makes_the_attended_object_depend_on_the_goal_alone(env):
    """sac.attention_bias false: no b parameter in any attention of π_θ (π_μ's networks keep
    theirs), and a b that prefers one object kind for every goal, which with the bias on pulls a
    goal that the goal term sends elsewhere, has no such term to learn."""
    cfg = with_overrides(preset("colour_shape"), {
        "num_envs": 4, "updates_per_step": 2, "holdout_goals": "blue_circle",
        "sac": {"theta_object_attention": True, "attention_toward": 10.0, "attention_bias": False}})
    gpim = GPIM(cfg, env)
    assert gpim.mu_sac.config.attention_bias and not gpim.theta_sac.config.attention_bias
    state = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))  # (names and shapes only: traced, not run)
    flat = lambda t: ["/".join(str(getattr(k, "key", k)) for k in p) for p, _ in jax.tree_util.tree_flatten_with_path(t)[0]]  # noqa: E731
    theta_names = flat(state.theta.params)
    assert any(n.endswith("ObjectAttention_0/A") for n in theta_names)
    assert not any(n.endswith("/b") for n in theta_names), theta_names
    _traced_train_step(gpim, state)
    # the module's score is gᵀ(A ⊙ mask)f exactly; with the bias on, the same A plus a b gives the
    # networks' score with bᵀf added (so the flag changes the module, not only its init)
    names, pos = ["red_square", "blue_circle", "red_circle"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]]
    obs = _obs(env, names, pos)[None]
    goal = _code("blue", "circle")[None]
    start, count, od, fd = env.object_slots
    objs = obs[..., start:start + count * (od + fd)].reshape((1, count, od + fd))
    b = np.zeros((fd,), np.float32)
    b[0] = 5.0
    mask = env.goal_object_mask("code")

    @jax.jit
    def scores(key, b):  # the score without and with the bias b, for a random A
        A = jax.random.normal(key, (4, fd))
        return [attend_objects(goal, objs[..., :od], objs[..., od:], A, bias, mask)[2] for bias in (jnp.zeros((fd,)), b)]

    s0, s1 = map(np.asarray, scores(jax.random.PRNGKey(1), b))
    np.testing.assert_allclose(s1 - s0, objs[..., od:] @ b, atol=1e-5)
    with pytest.raises(ConfigError, match="attention_bias false needs"):
        SACConfig(attention_bias=False)


def test_attention_init_scale_sets_the_spread_of_A_for_theta_only(env):
    """sac.attention_init_scale s: every attention A of π_θ starts as N(0, s²) (its entries'
    standard deviation over all heads is s within sampling error, and scaling s scales A for the
    same key), π_μ's networks keep the default, and it needs an attention."""
    from experiments.colour_shape_attention import heads

    def theta_As(scale):
        cfg = with_overrides(preset("colour_shape"), {
            "num_envs": 4, "updates_per_step": 2, "holdout_goals": "blue_circle",
            "sac": {"theta_object_attention": True, "attention_toward": 10.0, "attention_init_scale": scale}})
        gpim = GPIM(cfg, env)
        assert gpim.mu_sac.config.attention_init_scale == 1.0
        state = gpim.init(jax.random.PRNGKey(0))
        return [np.asarray(h["A"]) for net in ("actor", "critic")
                for h in heads(state.theta.params[net]).values()]

    one, tenth = theta_As(1.0), theta_As(0.1)
    assert len(one) == 3  # the actor's head and both critic heads
    for a, b in zip(one, tenth):
        np.testing.assert_allclose(b, 0.1 * a, rtol=1e-5, atol=1e-7)
    spread = np.concatenate([a.ravel() for a in one]).std()
    assert 0.7 < spread < 1.3, spread
    with pytest.raises(ConfigError, match="attention_init_scale must be > 0"):
        SACConfig(theta_object_attention=True, attention_init_scale=0.0)
    with pytest.raises(ConfigError, match="attention_init_scale needs"):
        SACConfig(attention_init_scale=0.1)


def test_attention_heads_each_pool_their_own_object_into_their_own_mlp_rows(env):
    """sac.attention_heads H: A is [H, G, F] (H = 1 keeps [G, F]); head h's pooled offset is the
    attention with A[h] alone, and it enters the MLP in its own rows: a 2-head network whose MLP
    reads one head only equals the 1-head network with that head's A, whichever head it is."""
    from gpim_jax.networks import AttentionSpec, ObjectAttention

    start, count, od, fd = env.object_slots
    obs = _obs(env, ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]])
    goals = np.stack([_code("red", "square"), _code("blue", "circle"), _code("blue", "square")])
    x = np.concatenate([np.broadcast_to(obs, (3, obs.shape[-1])), goals], -1)
    split, mask = obs.shape[-1], env.goal_object_mask("code")
    one = ObjectAttention((8,), 3, split, AttentionSpec(env.object_slots, mask=mask, init_scale=3.0))
    two = ObjectAttention((8,), 3, split, AttentionSpec(env.object_slots, mask=mask, init_scale=3.0, heads=2))
    p1, p2 = jax.jit(one.init)(jax.random.PRNGKey(0), x), jax.jit(two.init)(jax.random.PRNGKey(1), x)
    p1, p2 = jax.tree_util.tree_map(np.asarray, (p1, p2))  # (host copies: the edits below are numpy)
    assert p1["params"]["A"].shape == (4, fd) and p2["params"]["A"].shape == (2, 4, fd)
    assert p2["params"]["b"].shape == (2, fd)
    k1 = p1["params"]["MLP_0"]["Dense_0"]["kernel"]  # rows: state outside the objects, then pooled
    n_state = k1.shape[0] - od
    assert p2["params"]["MLP_0"]["Dense_0"]["kernel"].shape[0] == n_state + 2 * od
    out1 = np.asarray(jax.jit(one.apply)(p1, x))
    assert not np.allclose(out1[0], out1[1])  # the goal changes the output
    two_apply = jax.jit(two.apply)
    for h in (0, 1):
        q = {"params": dict(p2["params"])}
        q["params"]["A"] = q["params"]["A"].copy()
        q["params"]["A"][h] = p1["params"]["A"]
        q["params"]["b"] = q["params"]["b"].copy()
        q["params"]["b"][h] = p1["params"]["b"]
        kernel = np.zeros((n_state + 2 * od, k1.shape[1]), np.float32)
        kernel[:n_state] = k1[:n_state]
        kernel[n_state + h * od:n_state + (h + 1) * od] = k1[n_state:]
        q["params"]["MLP_0"] = {**p1["params"]["MLP_0"], "Dense_0": {**p1["params"]["MLP_0"]["Dense_0"], "kernel": kernel}}
        np.testing.assert_allclose(np.asarray(two_apply(q, x)), out1, rtol=1e-5, atol=1e-5)
    with pytest.raises(ConfigError, match="attention_heads must be >= 1"):
        SACConfig(theta_object_attention=True, attention_heads=0)
    with pytest.raises(ConfigError, match="attention_heads needs"):
        SACConfig(attention_heads=2)
    with pytest.raises(ConfigError, match="exclude each other"):
        SACConfig(theta_object_attention=True, attention_heads=2, attention_toward=10.0)


def test_theta_networks_get_the_configured_heads_and_mu_one(env):
    cfg = with_overrides(preset("colour_shape"), {
        "num_envs": 4, "updates_per_step": 2, "holdout_goals": "blue_circle",
        "sac": {"theta_object_attention": True, "attention_heads": 4}})
    gpim = GPIM(cfg, env)
    state = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))  # (shapes only: the init traced, not run)
    for net in ("actor", "critic"):
        for name, p in state.theta.params[net]["params"].items():
            if name.startswith("ObjectAttention"):
                assert p["A"].shape[0] == 4 and p["A"].ndim == 3, (net, name)
    assert gpim.mu_sac.config.attention_heads == 1


def test_attention_pattern_names_each_flip_and_counts_diagonal_heads():
    """experiments.colour_shape_attention.pattern: a table whose every goal prefers the object with
    its colour swapped (RC -> BC, ...) is a colour flip, and so on; a mixed table is "other"."""
    from experiments.colour_shape_attention import pattern, pattern_summary

    def table(best):  # score rows with their maximum at the given kind
        return np.eye(4)[list(best)] * 5.0

    assert pattern(table([0, 1, 2, 3])) == "diagonal"
    assert pattern(table([2, 3, 0, 1])) == "colour flip"
    assert pattern(table([1, 0, 3, 2])) == "shape flip"
    assert pattern(table([3, 2, 1, 0])) == "both flipped"
    assert pattern(table([0, 0, 2, 3])) == "other"
    lines = pattern_summary({"actor/ObjectAttention_0/h0": table([1, 0, 3, 2]),
                             "actor/ObjectAttention_0/h1": table([0, 1, 2, 3]),
                             "critic/ObjectAttention_0": table([0, 1, 2, 3])})
    assert lines == ["theta actor/ObjectAttention_0: 1 of 2 heads diagonal (h0 shape flip, h1 diagonal)",
                     "theta critic/ObjectAttention_0: 1 of 1 heads diagonal (h0 diagonal)"]
