"""Colour-shape navigation: render, goal spec, distance/success, the held-out goal set."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import tiny_config
from envs import make_env
from envs.colour_shape import ABSENT, BLUE_CIRCLE, combo_index
from gpim_jax.train_step import GPIM, init_state, make_train_call


@pytest.fixture(scope="module")
def env():
    return make_env("colour_shape")


@functools.lru_cache(maxsize=None)
def _jit(env, name, **static):
    """``env.<name>`` (with the keyword arguments ``static`` fixed), jitted once per env."""
    return jax.jit(functools.partial(getattr(env, name), **static))


def _state(env, agent, names, pos):
    combos = np.array([combo_index(*n.split("_")) for n in names], np.int32)
    return _jit(env, "state_from_layout")(np.asarray(agent, np.float32), combos, np.asarray(pos, np.float32))


def test_view_is_distance_per_combination_and_code_names_the_nearest_object(env):
    s = _state(env, [2.0, 2.0], ["red_square", "blue_circle", "blue_square"], [[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]])
    view = np.asarray(_jit(env, "goal_view")(s))
    want = np.full(4, ABSENT)
    want[combo_index("red", "square")] = 1.0
    want[combo_index("blue", "circle")] = 6.0
    want[combo_index("blue", "square")] = 5.0
    np.testing.assert_allclose(view, want, atol=1e-5)  # red circle is absent
    code_of = jax.jit(lambda v: env.render_goal(v, "code"))
    code = np.asarray(code_of(view))
    np.testing.assert_array_equal(code, [1, 0, 0, 1])  # colour red, shape square
    # after walking to the blue circle, the code is blue circle
    for _ in range(6):
        s = _jit(env, "step")(s, np.array([1.0, 0.0], np.float32))
    np.testing.assert_array_equal(np.asarray(code_of(_jit(env, "goal_view")(s))), [0, 1, 1, 0])


def test_render_is_deterministic_and_goal_spec_matches_what_pi_theta_gets(env):
    views = jax.jit(lambda key: jax.vmap(env.goal_view)(jax.vmap(env.reset)(jax.random.split(key, 6))))(jax.random.PRNGKey(0))
    for mode in env.render_modes:
        g = GPIM(tiny_config(env="colour_shape", goal_render=mode), env)
        a, b = np.asarray(jax.jit(g.render)(views)), np.asarray(jax.jit(g.render)(views))
        np.testing.assert_array_equal(a, b)
        assert a.shape[1:] == tuple(g.goal_spec.shape) and str(a.dtype) == g.goal_spec.dtype
    img_grey, img_white = map(np.asarray, jax.jit(lambda v: (env.render_goal(v, "image"), env.render_goal(v, "image_white")))(
        views[0]))
    np.testing.assert_allclose(img_grey[0, 0], 0.5, atol=1e-4)
    np.testing.assert_allclose(img_white[0, 0], 1.0, atol=1e-4)
    np.testing.assert_allclose(img_grey[25, 25], img_white[25, 25], atol=1e-3)  # same shape, same colour


def test_distance_and_success_hand_computed(env):
    achieved = np.array([[ABSENT, 3.0, 0.5, 4.0], [ABSENT, 3.0, 0.5, 0.8]], np.float32)
    distance, success = jax.jit(lambda combo, achieved: (lambda goal: (env.goal_distance(achieved, goal), env.success(achieved, goal)))(
        env.view_of_combo(combo)))(np.int32(combo_index("blue", "square")), achieved)
    # distance of the agent to the goal's object (blue square = index 3) over 10
    np.testing.assert_allclose(np.asarray(distance), [0.4, 0.08], atol=1e-6)
    np.testing.assert_array_equal(np.asarray(success), [False, True])


def test_eval_tasks_hold_their_target_and_blue_circle_set(env):
    eval_tasks = jax.jit(env.eval_tasks, static_argnums=(1, 2))
    s0, gv = eval_tasks(jax.random.PRNGKey(3), 64)
    target = np.asarray(gv).argmin(-1)
    combos = np.asarray(s0.pipeline_state["combos"])
    assert all(t in c for t, c in zip(target, combos))  # the goal's object is in the layout
    assert len(set(target.tolist())) == 4
    s0, gv = eval_tasks(jax.random.PRNGKey(3), 64, "blue_circle")
    assert np.all(np.asarray(gv).argmin(-1) == BLUE_CIRCLE)
    assert all(BLUE_CIRCLE in c for c in np.asarray(s0.pipeline_state["combos"]))
    for c in np.asarray(s0.pipeline_state["combos"]):
        assert len(set(c.tolist())) == 3  # still three distinct combinations
    with pytest.raises(ValueError, match="no goal set"):
        env.eval_tasks(jax.random.PRNGKey(0), 4, "green_triangle")


def test_held_out_goals_never_reach_pi_theta(env):
    cfg = tiny_config(env="colour_shape", num_skills=4, num_envs=16, holdout_goals="blue_circle",
                      buffer_size=16 * 20 * 2)
    state = init_state(cfg, env)
    call = make_train_call(cfg, env)
    state, _ = call(state)
    mu_goal = np.asarray(state.mu_buffer.data["next_view"]).argmin(-1)
    th_goal = np.asarray(state.theta_buffer.data["goal_view"]).argmin(-1)
    filled = np.asarray(state.theta_buffer.data["done"]).shape[0]
    assert filled and (mu_goal == BLUE_CIRCLE).any()  # π_μ does reach the blue circle ...
    assert not (th_goal == BLUE_CIRCLE).any()  # ... but π_θ is never asked to


def test_holdout_needs_a_known_goal_set():
    from gpim_jax.train import build

    with pytest.raises(ValueError, match="no goal set"):
        build(tiny_config(env="colour_shape", holdout_goals="magenta"))
    with pytest.raises(ValueError, match="no goal set"):
        build(tiny_config(env="nav2d", holdout_goals="blue_circle"))


def test_discriminator_sees_which_object_not_where():
    from envs.colour_shape import ColourShapeNav

    env = ColourShapeNav(disc_mode="centred")
    names = ["red_square", "blue_circle", "blue_square"]
    pos = np.array([[2.0, 3.0], [8.0, 2.0], [5.0, 6.0]], np.float32)
    view_and_features = jax.jit(lambda s: (lambda v: (v, env.disc_features(v)))(env.goal_view(s)))
    a, fa = map(np.asarray, view_and_features(_state(env, [2.0, 2.5], names, pos)))
    b, fb = map(np.asarray, view_and_features(_state(env, [4.0, 4.5], names, pos + 2.0)))  # the whole scene shifted
    np.testing.assert_allclose(fa, fb, atol=1e-5)  # where the scene is does not matter
    assert fa[combo_index("red", "circle")] == 0.0  # absent
    np.testing.assert_allclose(fa.sum(), 0.0, atol=1e-5)  # centred over the present objects
    assert fa.argmin() == combo_index("red", "square")  # closest to the red square
    # known value: distances (0.5, 6.02, 4.03) -> (d - mean) / (std + 1)
    d = np.asarray(a)[[combo_index("red", "square"), combo_index("blue", "circle"), combo_index("blue", "square")]]
    want = (d - d.mean()) / (d.std() + 1.0)
    np.testing.assert_allclose(fa[[combo_index("red", "square"), combo_index("blue", "circle"),
                                   combo_index("blue", "square")]], want, rtol=1e-5)
    from gpim_jax.train_step import GPIM

    g = GPIM(tiny_config(env="colour_shape"), env)
    assert g.disc.features is not None  # q_φ reads these features, not the raw distances
    assert tuple(g.disc.view_low) == env.disc_feature_bounds[0]


def test_default_discriminator_sees_only_the_object_the_agent_is_at(env):
    assert env.disc_mode == "touched"
    views = np.array([[0.3, 3.0, ABSENT, 4.0], [2.0, 3.0, ABSENT, 0.0], [2.0, 0.6, ABSENT, 0.9]], np.float32)
    f = np.asarray(jax.jit(env.disc_features)(views))
    np.testing.assert_array_equal(f, [[1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]])  # 0.6 > touch radius
    with pytest.raises(ValueError, match="disc_mode"):
        type(env)(disc_mode="psychic")


def test_agent_stops_at_the_first_object_its_move_touches():
    from envs.colour_shape import ColourShapeNav

    names = ["red_square", "blue_circle", "blue_square"]
    pos = [[3.0, 2.2], [5.0, 2.0], [8.0, 8.0]]
    env = ColourShapeNav()
    s = _state(env, [2.0, 2.0], names, pos)
    step = jax.jit(env.step)
    right = np.array([1.0, 0.0], np.float32)
    s = step(s, right)  # passes 0.2 from the red square: stops on it
    np.testing.assert_allclose(np.asarray(s.pipeline_state["agent"]), [3.0, 2.2], atol=1e-6)
    assert bool(s.pipeline_state["stopped"])
    for a in ([1.0, 0.0], [-1.0, 1.0]):  # and stays there
        s = step(s, np.array(a, np.float32))
    np.testing.assert_allclose(np.asarray(s.pipeline_state["agent"]), [3.0, 2.2], atol=1e-6)
    valid, combo = jax.jit(lambda s: (lambda v: (env.goal_valid(v), env.goal_combo(v)))(env.goal_view(s)))(s)
    assert bool(valid) and int(combo) == combo_index("red", "square")
    # a long move that crosses two objects stops at the first one on its way
    s = _state(env, [4.2, 2.0], names, pos)
    s = step(s, right)
    np.testing.assert_allclose(np.asarray(s.pipeline_state["agent"]), [5.0, 2.0], atol=1e-6)
    # without stop_at_object the agent walks through
    free = ColourShapeNav(stop_at_object=False)
    free_step = jax.jit(lambda s, a: (lambda s: (s, free.goal_valid(free.goal_view(s))))(free.step(s, a)))
    s, valid = free_step(_state(free, [2.0, 2.0], names, pos), right)
    np.testing.assert_allclose(np.asarray(s.pipeline_state["agent"]), [3.0, 2.0], atol=1e-6)
    assert bool(valid)  # 0.2 from the red square: at it
    s, valid = free_step(s, right)
    assert not bool(valid)  # (4, 2): 1.0 from the blue circle


def test_pi_theta_starts_where_its_goal_object_is(env):
    keys = jax.random.split(jax.random.PRNGKey(5), 200)
    goals = jax.jit(jax.vmap(env.view_of_combo))(np.arange(200, dtype=np.int32) % 4)
    s0 = jax.jit(jax.vmap(env.reset_for_goal))(keys, goals)
    combos = np.asarray(s0.pipeline_state["combos"])
    target = np.asarray(goals).argmin(-1)
    assert all(t in c for t, c in zip(target, combos))
    assert all(len(set(c.tolist())) == 3 for c in combos)
    slot = np.array([list(c).index(t) for t, c in zip(target, combos)])
    assert len(set(slot.tolist())) == 3  # the goal's object is not always in the same slot


def test_goals_that_name_no_object_are_replaced_by_valid_ones(env):
    g = GPIM(tiny_config(env="colour_shape", num_skills=4), env)
    views = np.array([[0.0, 3.0, 4.0, ABSENT], [2.0, 3.0, 4.0, ABSENT], [ABSENT, 3.0, 0.0, 5.0],
                      [ABSENT, 1.0, 2.0, 3.0]], np.float32)
    skill = np.array([0, 1, 2, 3], np.int32)
    out_v, out_s, valid = jax.jit(lambda views, skill, key: (lambda v, s: (v, s, env.goal_valid(v)))(
        *g.hold_out(views, skill, key)))(views, skill, jax.random.PRNGKey(0))
    assert bool(np.asarray(valid).all())  # only goals at an object reach π_θ
    for v, s in zip(np.asarray(out_v), np.asarray(out_s)):  # each with its own skill
        assert (s == 0 and v[0] == 0.0) or (s == 2 and v[2] == 0.0)


def test_goalless_after_switches_the_goalless_score_on_by_env_steps():
    """``disc.goalless_after``: a train step before it equals one without the goalless score;
    from it on, views at no object score the floor."""
    from gpim_jax.config import DiscConfig
    from gpim_jax.train_step import make_train_step

    env = make_env("colour_shape")
    per_step = 2 * 4 * env.episode_length  # both policies, 4 envs each
    cfgs = {name: tiny_config(env="colour_shape", disc=DiscConfig(hidden=16, **d)) for name, d in {
        "plain": {},
        "after": {"goalless_log_q": -5.0, "goalless_after": per_step},
    }.items()}
    out = {}
    s0 = init_state(cfgs["plain"], env)  # the same initial state for both (the score adds no parameters)
    for name, cfg in cfgs.items():
        step = jax.jit(make_train_step(cfg, env))
        s, m1 = step(s0)
        s, m2 = step(s)
        out[name] = (m1, m2)
    f = lambda m: np.asarray(m["mu/rollout_reward"])  # noqa: E731
    # before the switch every metric (π_μ's and π_θ's critic losses from their batch rewards, q_φ's
    # loss) is that of the run without the goalless score (to rounding: q_φ's loss is a weighted mean)
    for k, v in out["plain"][0].items():
        np.testing.assert_allclose(np.asarray(out["after"][0][k]), np.asarray(v), rtol=1e-5, atol=1e-6, err_msg=k)
    assert f(out["plain"][1]) > -5.0 + np.log(4.0) + 0.5  # q_φ alone scores them otherwise
    # from the switch on, views at no object score the floor: −5 + log 4 (no π_μ episode reaches an
    # object this early), so π_μ's rollout reward is the floor's
    np.testing.assert_allclose(f(out["after"][1]), -5.0 + np.log(4.0), rtol=1e-5)


def test_goalless_stagger_releases_skills_one_at_a_time():
    from gpim_jax.config import DiscConfig

    env = make_env("colour_shape")
    cfg = tiny_config(env="colour_shape", disc=DiscConfig(goalless_log_q=-5.0, goalless_after=100, goalless_stagger=50))
    on = jax.jit(GPIM(cfg, env).goalless_on)
    skills = np.arange(4, dtype=np.int32)
    assert np.asarray(on(np.int32(99), skills)).tolist() == [False] * 4
    assert np.asarray(on(np.int32(100), skills)).tolist() == [True, False, False, False]
    assert np.asarray(on(np.int32(200), skills)).tolist() == [True, True, True, False]
    assert GPIM(tiny_config(env="colour_shape"), env).goalless_on(jnp.int32(0), skills) is None


def test_every_experiment_variant_builds_and_attend_variants_leave_attention_as_the_goal_path():
    from experiments.colour_shape import VARIANTS
    from gpim_jax.config import preset, with_overrides
    from gpim_jax.train_step import GPIM

    env = make_env("colour_shape")
    for name, overrides in VARIANTS.items():
        gpim = GPIM(with_overrides(preset("colour_shape"), overrides), env)
        if "_attend" in name:
            assert gpim.theta_sac.trunk_hide == tuple(env.identity_slots), name
            assert not gpim.theta_sac.config.attention_bias and gpim.mu_sac.config.attention_bias, name
            assert gpim.config.holdout_goals == "blue_circle"
        if name.endswith(("_soft", "_uniform")):  # π_θ's attention starts near uniform; π_μ's as it was
            assert gpim.theta_sac.config.attention_init_scale == 0.1 and gpim.mu_sac.config.attention_init_scale == 1.0
            assert gpim.theta_sac.config.attention_toward == (0.0 if name.endswith("_uniform") else 10.0), name
        if name.endswith("_heads"):  # uniform's π_θ with four heads; π_μ keeps one
            assert gpim.theta_sac.config.attention_heads == 4 and gpim.mu_sac.config.attention_heads == 1, name
            assert gpim.theta_sac.config.attention_init_scale == 0.1 and gpim.theta_sac.config.attention_toward == 0.0
        if name.startswith("heldout_image_factorised_attend_heads"):  # the table, or every goal rendered
            assert (gpim.theta_sac.encoder.table is not None) == (not name.endswith("_rendered")), name
            assert gpim.theta_sac.config.attention_heads == 4, name


def test_colour_shape_seeds_table_mean_and_t_interval(tmp_path, capsys):
    """experiments.colour_shape_seeds: the mean and the Student-t 95% half-width over the runs
    (t = 2.447 for 7 seeds, not the normal 1.96)."""
    import json

    from experiments.colour_shape_seeds import main

    held = [0.98, 0.96, 0.98, 0.16, 0.96, 0.96, 0.98]
    runs = []
    for seed, h in enumerate(held):
        d = tmp_path / f"s{seed}"
        d.mkdir()
        (d / "config.json").write_text(json.dumps({"seed": seed}))
        (d / "colour_shape.json").write_text(json.dumps(
            {"success": {"code/all": {"success": 1.0}, "code/blue_circle": {"success": h}}}))
        runs.append(str(d))
    out = main(runs)
    v = np.array(held)
    assert out["code/blue_circle"]["n"] == 7
    np.testing.assert_allclose(out["code/blue_circle"]["mean"], v.mean())
    np.testing.assert_allclose(out["code/blue_circle"]["ci95"], 2.447 * v.std(ddof=1) / np.sqrt(7))
    assert out["code/all"] == {"n": 7, "mean": 1.0, "ci95": 0.0}
    assert "| 3 | 1.00 | 0.16 |" in capsys.readouterr().out
