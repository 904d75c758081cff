"""Object manipulation (envs/push.py): pushing physics, walls, goal view / render, metric, GPIM."""

import functools

import jax
import numpy as np
import pytest

from conftest import tiny_config
from envs import make_env
from envs.push import ObjectPush

# slots: colour * num_shapes + shape, default 2×2: 0 red circle, 1 red square, 2 green circle, 3 green square
RED_CIRCLE, RED_SQUARE, GREEN_CIRCLE, GREEN_SQUARE = 0, 1, 2, 3


@pytest.fixture(scope="module")
def env():
    return ObjectPush()


@pytest.fixture(scope="module")
def step(env):
    return jax.jit(env.step)


@pytest.fixture(scope="module")
def tasks(env):
    return jax.jit(lambda k: env.eval_tasks(k, 32))(jax.random.PRNGKey(7))


def _host(tree):
    return jax.tree_util.tree_map(np.asarray, tree)


@functools.lru_cache(maxsize=None)
def _jit(env, name):
    """``env.<name>``, jitted once per env (not one compile per eager op)."""
    return jax.jit(getattr(env, name))


def _state(env, agent, blocks, slots, start=None):
    """``env.make_state`` (jitted), as a host copy."""
    f32 = lambda x: None if x is None else np.asarray(x, np.float32)  # noqa: E731
    return _host(_jit(env, "make_state")(f32(agent), f32(blocks), np.asarray(slots, np.int32), f32(start)))


def run(step, state, actions):
    for a in actions:
        state = step(state, np.asarray(a, np.float32))
    return _host(state)


def test_registered_and_sizes(env):
    assert isinstance(make_env("push"), ObjectPush)
    reset = jax.jit(env.reset)
    s = _host(reset(jax.random.PRNGKey(0)))
    assert s.obs.shape == (env.observation_size,)
    assert _jit(env, "goal_view")(s).shape == (env.view_size,)
    ps = s.pipeline_state
    assert int(ps["slots"][0]) != int(ps["slots"][1])  # two distinct colour-shape combinations
    np.testing.assert_array_equal(ps["blocks"], ps["start"])
    s2 = reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(s.obs, s2.obs)


def test_walking_into_a_block_pushes_it_and_not_the_other(env, step):
    r = env.radius
    s = _state(env, agent=[3.0, 5.0], blocks=[[3.2 + r, 5.0], [7.0, 8.0]], slots=[RED_CIRCLE, GREEN_SQUARE])
    s = run(step, s, [[1.0, 0.0]])
    ps = s.pipeline_state
    np.testing.assert_allclose(ps["agent"], [4.0, 5.0], atol=1e-5)
    np.testing.assert_allclose(ps["blocks"][0], [4.0 + r, 5.0], atol=1e-5)  # contact distance ahead
    np.testing.assert_allclose(ps["blocks"][1], [7.0, 8.0], atol=1e-6)  # the other block stays
    s = run(step, s, [[1.0, 0.0]] * 2)
    np.testing.assert_allclose(s.pipeline_state["blocks"][0], [6.0 + r, 5.0], atol=1e-5)  # one unit a step
    np.testing.assert_allclose(s.pipeline_state["blocks"][1], [7.0, 8.0], atol=1e-6)
    np.testing.assert_allclose(s.pipeline_state["start"][0], [3.2 + r, 5.0], atol=1e-6)  # start kept
    # the obs follows the state: block 0's offset from the agent is (r, 0) / 5
    np.testing.assert_allclose(s.obs[2:4], [r / 5.0, 0.0], atol=1e-5)
    # walking past a block without touching it leaves it alone
    s = _state(env, agent=[3.0, 5.0], blocks=[[4.0, 5.3 + r], [7.0, 8.0]], slots=[RED_CIRCLE, GREEN_SQUARE])
    s = run(step, s, [[1.0, 0.0]] * 3)
    np.testing.assert_allclose(s.pipeline_state["blocks"], [[4.0, 5.3 + r], [7.0, 8.0]], atol=1e-6)
    np.testing.assert_allclose(s.pipeline_state["agent"], [6.0, 5.0], atol=1e-5)


def test_an_off_centre_push_keeps_the_block_ahead(env, step):
    # the agent passes 0.6 r beside the block's centre: the block ends up in front of it (a point
    # pushing along the contact line would deflect it sideways instead)
    r = env.radius
    s = _state(env, agent=[3.0, 5.0], blocks=[[3.2 + r, 5.0 + 0.6 * r], [1.0, 1.0]], slots=[RED_SQUARE, GREEN_CIRCLE])
    s = run(step, s, [[1.0, 0.0]])
    np.testing.assert_allclose(s.pipeline_state["blocks"][0], [4.0 + r, 5.0], atol=1e-5)
    # turning by 45° carries it along
    s = run(step, s, [[0.7, 0.7]] * 2)
    ps = s.pipeline_state
    u = np.array([1.0, 1.0]) / np.sqrt(2.0)
    np.testing.assert_allclose(ps["blocks"][0], np.asarray(ps["agent"]) + r * u, atol=1e-5)
    # walking away leaves it
    before = np.asarray(ps["blocks"][0])
    s = run(step, s, [[-1.0, 0.0]] * 2)
    np.testing.assert_allclose(s.pipeline_state["blocks"][0], before, atol=1e-6)


def test_contact_push_deflects_an_off_centre_block():
    env = ObjectPush(push="contact")
    r = env.radius
    s = _state(env, agent=[3.0, 5.0], blocks=[[3.2 + r, 5.0 + 0.6 * r], [1.0, 1.0]], slots=[RED_SQUARE, GREEN_CIRCLE])
    s = _host(jax.jit(env.step)(s, np.array([1.0, 0.0], np.float32)))
    b = np.asarray(s.pipeline_state["blocks"][0])
    assert b[1] > 5.0 + 0.6 * r + 0.1  # pushed sideways, off the agent's line
    assert np.linalg.norm(b - np.asarray(s.pipeline_state["agent"])) >= r - 1e-5


def test_push_direction_follows_the_move(env, step):
    # agent below the block, moving up: the block goes up
    r = env.radius
    s = _state(env, agent=[5.0, 3.0], blocks=[[5.0, 3.2 + r], [1.0, 1.0]], slots=[RED_SQUARE, GREEN_CIRCLE])
    s = run(step, s, [[0.0, 1.0]] * 2)
    np.testing.assert_allclose(s.pipeline_state["blocks"][0], [5.0, 5.0 + r], atol=1e-5)


def test_walls_clip(env, step, tasks):
    r = env.radius
    s = _state(env, agent=[9.6 - 2 * r, 5.0], blocks=[[9.9 - r, 5.0], [2.0, 2.0]], slots=[RED_CIRCLE, GREEN_CIRCLE])
    s = run(step, s, [[1.0, 0.0]] * 3)
    ps = s.pipeline_state
    np.testing.assert_allclose(ps["blocks"][0], [10.0 - r, 5.0], atol=1e-5)  # block stops at the wall
    assert float(ps["agent"][0]) <= 10.0 - 2 * r + 1e-4  # the agent does not go into the block
    assert float(np.linalg.norm(ps["agent"] - ps["blocks"][0])) >= r - 1e-4
    # the agent alone at a corner
    s = _state(env, agent=[9.8, 0.3], blocks=[[5.0, 5.0], [2.0, 2.0]], slots=[RED_CIRCLE, GREEN_CIRCLE])
    s = run(step, s, [[1.0, -1.0]] * 2)
    np.testing.assert_allclose(s.pipeline_state["agent"], [10.0, 0.0], atol=1e-6)
    # actions beyond [-1, 1] are clipped
    s = _state(env, agent=[5.0, 5.0], blocks=[[1.0, 9.0], [2.0, 2.0]], slots=[RED_CIRCLE, GREEN_CIRCLE])
    s = run(step, s, [[5.0, -3.0]])
    np.testing.assert_allclose(s.pipeline_state["agent"], [6.0, 4.0], atol=1e-6)
    # random rollouts keep everything inside the arena
    s = tasks[0]
    vstep = jax.jit(jax.vmap(env.step))
    for a in np.random.default_rng(3).uniform(-1.5, 1.5, (20,) + s.obs.shape[:1] + (2,)).astype(np.float32):
        s = vstep(s, a)
    s = _host(s)
    assert float(s.pipeline_state["agent"].min()) >= 0.0 and float(s.pipeline_state["agent"].max()) <= 10.0
    assert float(s.pipeline_state["blocks"].min()) >= r - 1e-6
    assert float(s.pipeline_state["blocks"].max()) <= 10.0 - r + 1e-6
    assert float(np.abs(s.pipeline_state["blocks"] - s.pipeline_state["start"]).max()) > 0.5  # blocks got pushed


def test_goal_view_holds_no_agent_position(env):
    a = _state(env, agent=[1.0, 1.0], blocks=[[4.0, 5.0], [7.0, 8.0]], slots=[RED_CIRCLE, GREEN_SQUARE])
    b = _state(env, agent=[8.0, 2.0], blocks=[[4.0, 5.0], [7.0, 8.0]], slots=[RED_CIRCLE, GREEN_SQUARE])
    np.testing.assert_array_equal(_jit(env, "goal_view")(a), _jit(env, "goal_view")(b))


VIEW_MODES = ("target", "moved", "displacement")


@pytest.mark.parametrize("view_mode", VIEW_MODES)
def test_render_encodes_the_block_that_moved_most(view_mode):
    env = ObjectPush(view_mode=view_mode)
    render = jax.jit(lambda v: env.render_goal(v, "state"))
    # red square moved 0.5, green circle moved |(2, 1)|: the goal is "green circle at (8, 7)"
    s = _state(env, agent=[5.0, 5.0], blocks=[[2.5, 2.0], [8.0, 7.0]], slots=[RED_SQUARE, GREEN_CIRCLE],
                       start=[[2.0, 2.0], [6.0, 6.0]])
    goal_view = _jit(env, "goal_view")
    view = np.asarray(goal_view(s))
    slots = view.reshape(env.num_slots, env.slot_fields)
    np.testing.assert_allclose(slots[RED_SQUARE, :3], [1.0, 2.5, 2.0], atol=1e-6)
    np.testing.assert_allclose(slots[GREEN_CIRCLE, :3], [1.0, 8.0, 7.0], atol=1e-6)
    if view_mode == "target":  # a flag on the block that moved most
        np.testing.assert_array_equal(slots[[RED_SQUARE, GREEN_CIRCLE], 3], [0.0, 1.0])
    else:
        np.testing.assert_allclose(np.asarray(_jit(env, "moved")(view))[[RED_SQUARE, GREEN_CIRCLE]], [0.5, np.sqrt(5.0)], atol=1e-4)
    np.testing.assert_array_equal(slots[RED_CIRCLE], 0.0)  # absent combinations are zeros
    np.testing.assert_array_equal(slots[GREEN_SQUARE], 0.0)
    want = [0.0, 1.0, 1.0, 0.0, 8.0, 7.0]  # colour green, shape circle, x, y
    np.testing.assert_allclose(render(view), want, atol=1e-6)
    np.testing.assert_array_equal(render(view), render(view))
    np.testing.assert_allclose(env.render_goal(view, "state"), want, atol=1e-6)  # jit == eager
    # the other way round: the red square moved most
    s = _state(env, agent=[5.0, 5.0], blocks=[[5.0, 2.0], [6.5, 6.0]], slots=[RED_SQUARE, GREEN_CIRCLE],
                       start=[[2.0, 2.0], [6.0, 6.0]])
    np.testing.assert_allclose(render(goal_view(s)), [1.0, 0.0, 0.0, 1.0, 5.0, 2.0], atol=1e-6)
    # nothing moved: the first present block (lowest slot), at its position
    s = _state(env, agent=[5.0, 5.0], blocks=[[6.0, 6.0], [2.0, 3.0]], slots=[GREEN_SQUARE, RED_SQUARE])
    np.testing.assert_allclose(render(goal_view(s)), [1.0, 0.0, 0.0, 1.0, 2.0, 3.0], atol=1e-6)
    with pytest.raises(ValueError):
        env.render_goal(view, "image")


def test_goal_spec_matches_gpim_render(env, tasks):
    from gpim_jax.train_step import GPIM

    gpim = GPIM(tiny_config(env="push"), env)
    views = tasks[1][:6]
    goals = jax.jit(gpim.render)(views)
    spec = gpim.goal_spec
    assert spec.kind == "vector"
    assert tuple(spec.shape) == goals.shape[1:]
    assert len(spec.low) == len(spec.high) == spec.shape[0]
    assert np.all(np.asarray(goals) >= np.asarray(spec.low)) and np.all(np.asarray(goals) <= np.asarray(spec.high))


def test_q_phi_sees_the_rendered_goal(env, tasks):
    from gpim_jax.train_step import GPIM

    views = tasks[1]
    whole = ObjectPush(disc_view="view")
    feats, rendered, batched, whole_feats = _host(jax.jit(lambda views: (
        env.disc_features(views), jax.vmap(lambda v: env.render_goal(v, "state"))(views),
        env.disc_features(views[None]), whole.disc_features(views)))(views))
    np.testing.assert_array_equal(feats, rendered)
    assert batched.shape == (1,) + feats.shape  # batched over any leading axes
    spec = env.goal_spec("state")
    assert env.disc_feature_bounds == (tuple(spec.low), tuple(spec.high))
    # the distractor's position does not change what q_φ sees
    a = _state(env, agent=[5.0, 5.0], blocks=[[6.0, 7.0], [2.0, 2.0]], slots=[RED_CIRCLE, GREEN_SQUARE],
                       start=[[4.0, 4.0], [2.0, 2.0]])
    b = _state(env, agent=[1.0, 9.0], blocks=[[6.0, 7.0], [8.0, 3.0]], slots=[RED_CIRCLE, GREEN_CIRCLE],
                       start=[[5.0, 6.0], [8.0, 3.0]])
    seen = jax.jit(lambda s: env.disc_features(env.goal_view(s)))
    np.testing.assert_array_equal(seen(a), seen(b))
    # GPIM's q_φ reads these features
    gpim = GPIM(tiny_config(env="push"), env)
    log_probs = jax.jit(lambda key, views: gpim.disc.log_probs(gpim.disc.init(key).params, views))(jax.random.PRNGKey(0), views)
    assert log_probs.shape == (views.shape[0], gpim.config.num_skills)
    np.testing.assert_array_equal(whole_feats, views)


@pytest.mark.parametrize("view_mode", VIEW_MODES)
def test_goal_distance_hand_computed(view_mode):
    env = ObjectPush(view_mode=view_mode)
    view = _jit(env, "goal_view")
    distance, success = _jit(env, "goal_distance"), _jit(env, "success")
    s = _state(env, agent=[5.0, 5.0], blocks=[[3.0, 4.0], [7.0, 2.0]], slots=[RED_CIRCLE, GREEN_SQUARE])
    goal, rendered = _host(jax.jit(lambda s, pos: (lambda g: (g, env.render_goal(g, "state")))(env.goal_view_for(s, 0, pos)))(
        s, np.array([6.0, 8.0], np.float32)))  # "red circle at (6, 8)"
    np.testing.assert_allclose(rendered, [1, 0, 1, 0, 6, 8], atol=1e-6)
    # untouched: the red circle is |(3, 4)| = 5 away -> 0.5
    np.testing.assert_allclose(distance(view(s), goal), 0.5, atol=1e-6)
    # the red circle pushed to (6, 7): 0.1; the distractor does not count
    moved = _state(env, agent=[5.0, 5.0], blocks=[[6.0, 7.0], [7.0, 2.0]], slots=[RED_CIRCLE, GREEN_SQUARE],
                           start=[[3.0, 4.0], [7.0, 2.0]])
    np.testing.assert_allclose(distance(view(moved), goal), 0.1, atol=1e-6)
    near = _state(env, agent=[5.0, 5.0], blocks=[[6.0, 6.5], [7.0, 2.0]], slots=[RED_CIRCLE, GREEN_SQUARE],
                          start=[[3.0, 4.0], [7.0, 2.0]])
    assert bool(success(view(near), goal)) is False  # 1.5 away
    wrong = _state(env, agent=[5.0, 5.0], blocks=[[3.0, 4.0], [6.0, 8.0]], slots=[RED_CIRCLE, GREEN_SQUARE],
                           start=[[3.0, 4.0], [7.0, 2.0]])
    np.testing.assert_allclose(distance(view(wrong), goal), 0.5, atol=1e-6)
    there = _state(env, agent=[5.0, 5.0], blocks=[[6.0, 8.5], [7.0, 2.0]], slots=[RED_CIRCLE, GREEN_SQUARE],
                           start=[[3.0, 4.0], [7.0, 2.0]])
    assert bool(success(view(there), goal)) is True
    # batched: [N, T, d] against [N, T, d]
    a = np.stack([np.asarray(view(s)), np.asarray(view(moved))])[None]
    g = np.broadcast_to(goal, a.shape)
    np.testing.assert_allclose(distance(a, g), [[0.5, 0.1]], atol=1e-6)


def test_eval_tasks(env, tasks):
    n = 32
    s0, goals = tasks
    assert goals.shape == (n, env.view_size)
    env.validate_goal_views(np.asarray(goals), trajectory=False)
    slot, g, d0 = map(np.asarray, jax.jit(lambda s0, goals: (
        env.goal_slot(goals), jax.vmap(lambda v: env.render_goal(v, "state"))(goals),
        env.goal_distance(jax.vmap(env.goal_view)(s0), goals)))(s0, goals))
    present = np.asarray(s0.pipeline_state["slots"])
    assert all(slot[i] in present[i] for i in range(n))  # the goal block is in the layout
    assert np.all(g[:, -2:] >= env.goal_margin) and np.all(g[:, -2:] <= env.size - env.goal_margin)
    # the goal view is the layout with the goal block moved to the goal: doing nothing scores
    # |start - goal| / 10
    idx = np.array([list(present[i]).index(slot[i]) for i in range(n)])
    start = np.asarray(s0.pipeline_state["blocks"])[np.arange(n), idx]
    np.testing.assert_allclose(d0, np.linalg.norm(start - g[:, -2:], axis=-1) / 10.0, atol=1e-5)
    # both blocks get to be the target
    assert 0 < idx.sum() < n


def test_tiny_train_step_runs_under_jit():
    from gpim_jax.train_step import init_state, make_train_call

    from gpim_jax.config import DiscConfig, SACConfig

    cfg = tiny_config(env="push", sac=SACConfig(hidden=16, layers=1, batch_size=8), disc=DiscConfig(hidden=16, layers=1))
    env = make_env("push")
    state = init_state(cfg, env)
    call = make_train_call(cfg, env, 1)
    state, metrics = call(state)
    assert int(state.train_steps) == 1
    assert int(state.env_steps) == cfg.env_steps_per_train_step(env.episode_length)
    for k in ("mu/critic_loss", "theta/critic_loss", "disc_loss", "delta_r"):
        assert np.isfinite(float(metrics[k])), k


def test_pi_theta_starts_where_its_goal_block_is(env, tasks):
    """π_θ's s̃_0 holds the block its goal names (reset_for_goal), in either slot, the other block
    a different combination; the layout (agent, block places) is p_0's."""
    _, goals = tasks
    n = goals.shape[0]
    keys = jax.random.split(jax.random.PRNGKey(3), n)
    s0 = jax.jit(jax.vmap(env.reset_for_goal))(keys, goals)
    slots = np.asarray(s0.pipeline_state["slots"])
    target = np.asarray(_jit(env, "goal_slot")(goals))
    assert all(t in s for t, s in zip(target, slots))
    assert all(s[0] != s[1] for s in slots)
    idx = np.array([list(s).index(t) for t, s in zip(target, slots)])
    assert 0 < idx.sum() < n  # not always the same slot
    free = jax.jit(jax.vmap(lambda k: env.reset(jax.random.split(k)[0])))(keys)  # its p_0 draw: same places
    np.testing.assert_allclose(np.asarray(s0.pipeline_state["blocks"]), np.asarray(free.pipeline_state["blocks"]), atol=0)
    assert not env.goal_free_reset
