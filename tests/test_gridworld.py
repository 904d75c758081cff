"""Discrete SAC on a chain MDP, and the gridworld envs (grid7, fourrooms) with GPIM on them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from envs.gridworld import ROOM_CODES, ROOMS
from gpim_jax.config import SACConfig, preset
from gpim_jax.sac import DiscreteSAC, Obs, Transition
from gpim_jax.train_step import GPIM, init_state, make_train_step
from tests.conftest import tiny_config

STAY, UP, DOWN, LEFT, RIGHT = range(5)


def onehot(a):
    return np.eye(5, dtype=np.float32)[a]  # (host math: jax.nn.one_hot's value)


_STEPS = {}


def run_actions(env, start, actions):
    """The cell after taking ``actions`` (indices) from ``start`` (x, y), one jitted step each."""
    if env.name not in _STEPS:
        _STEPS[env.name] = jax.jit(env._state), jax.jit(env.step)
    make, step = _STEPS[env.name]
    state = make(np.asarray(start, np.float32))
    for a in actions:
        state = step(state, onehot(a))
    return np.asarray(state.pipeline_state)


# -- discrete SAC on a chain ---------------------------------------------------------------------

N_CHAIN, GAMMA, ALPHA, N_UPDATES = 6, 0.9, 0.05, 400


def _chain():
    """States 0..5, actions 0 = left (clipped at 0), 1 = right; entering state 5 pays 1 and ends
    the episode. Returns the 10 transitions of states 0..4 as arrays."""
    s = np.repeat(np.arange(N_CHAIN - 1), 2)
    a = np.tile([0, 1], N_CHAIN - 1)
    s2 = np.where(a == 1, s + 1, np.maximum(s - 1, 0))
    r = (s2 == N_CHAIN - 1).astype(np.float32)
    return s, a, s2, r, 1.0 - r


def _soft_q():
    """Soft Q-iteration of the chain: Q = r + γ V(s'), V = α log Σ exp(Q / α), V(5) = 0 (terminal)."""
    s, a, s2, r, disc = _chain()
    q = np.zeros((N_CHAIN, 2))
    for _ in range(200):
        v = ALPHA * np.log(np.exp(q / ALPHA).sum(-1))
        v[N_CHAIN - 1] = 0.0
        q_new = np.zeros_like(q)
        q_new[s, a] = r + GAMMA * disc * v[s2]
        q = q_new
    return q[: N_CHAIN - 1]


def test_discrete_sac_learns_chain_mdp():
    s, a, s2, r, disc = (jnp.asarray(x) for x in _chain())
    eye = jnp.eye(N_CHAIN)
    no_goal = lambda n: jnp.zeros((n, 0))  # noqa: E731
    sac = DiscreteSAC(SACConfig(hidden=64, lr=3e-3, alpha=ALPHA, discount=GAMMA, tau=0.1, batch_size=64), action_size=2)
    state = jax.jit(sac.init)(jax.random.PRNGKey(0), Obs(state=jnp.zeros((1, N_CHAIN)), goal=no_goal(1)))

    def batch(key):
        i = jax.random.randint(key, (64,), 0, s.shape[0])  # uniform over the 10 transitions
        return Transition(
            obs=Obs(state=eye[s[i]], goal=no_goal(64)),
            action=jax.nn.one_hot(a[i], 2),
            reward=r[i].astype(jnp.float32),
            discount=disc[i].astype(jnp.float32),
            next_obs=Obs(state=eye[s2[i]], goal=None),
        )

    @jax.jit
    def train(state, key):
        def body(st, k):
            kb, ku = jax.random.split(k)
            return sac.update(st, batch(kb), ku)

        return jax.lax.scan(body, state, jax.random.split(key, N_UPDATES))

    state, metrics = train(state, jax.random.PRNGKey(1))
    assert np.all(np.isfinite(np.asarray(metrics["critic_loss"])))
    probe = Obs(state=eye[: N_CHAIN - 1], goal=no_goal(N_CHAIN - 1))

    @jax.jit
    def probes(params):  # greedy actions, min Q and π(right) at the probe states
        return (sac.act(params, probe, jax.random.PRNGKey(2), deterministic=True),
                sac.critic.apply(params["critic"], probe.state).min(0),
                jax.nn.softmax(sac.actor.apply(params["actor"], probe.state))[:, 1])

    greedy, q, p_right = map(np.asarray, probes(state.params))
    assert greedy.shape == (N_CHAIN - 1, 2)
    np.testing.assert_array_equal(greedy.argmax(-1), np.ones(N_CHAIN - 1))  # right everywhere
    # q: [5, 2]
    want = _soft_q()
    assert want[-1, 1] == pytest.approx(1.0) and want[0, 1] > 0.6  # the reference itself
    np.testing.assert_allclose(q, want, atol=0.1)
    # the actor is close to softmax(Q / α) on the right action
    z = np.exp(want / ALPHA - (want / ALPHA).max(-1, keepdims=True))
    want_p = (z / z.sum(-1, keepdims=True))[:, 1]  # softmax(want / α), on the host
    np.testing.assert_allclose(p_right, want_p, atol=0.15)


# -- the envs ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["grid7", "fourrooms"])
def test_render_is_deterministic_and_matches_goal_spec(name):
    env = make_env(name)
    views, blocked = jax.jit(lambda key: (lambda v: (v, env.blocked(v)))(env.sample_goal_views(key, 16)))(jax.random.PRNGKey(0))
    assert views.dtype == jnp.float32 and views.shape == (16, 2)
    np.testing.assert_array_equal(np.asarray(views), np.round(np.asarray(views)))  # integer cells
    assert not np.any(np.asarray(blocked))
    for mode in env.render_modes:
        spec = env.goal_spec(mode)
        render = jax.jit(jax.vmap(lambda v, m=mode: env.render_goal(v, m)))
        g1, g2 = render(views), render(views)
        np.testing.assert_array_equal(np.asarray(g1), np.asarray(g2))
        assert g1.shape[1:] == tuple(spec.shape) and g1.dtype == jnp.dtype(spec.dtype), (mode, g1.shape)
        if spec.low is not None:
            assert np.all(np.asarray(g1) >= np.asarray(spec.low)) and np.all(np.asarray(g1) <= np.asarray(spec.high))
    # what GPIM feeds π_θ has the shape of its goal spec
    gpim = GPIM(tiny_config(env=name), env)
    assert gpim.render_mode == env.default_render
    render = jax.jit(gpim.render)
    assert render(views).shape[1:] == tuple(gpim.goal_spec.shape)
    assert render(views[None]).shape == (1, 16) + tuple(gpim.goal_spec.shape)


@pytest.mark.parametrize("name", ["grid7", "fourrooms"])
def test_reset_has_fixed_dtypes_and_steps_keep_them(name):
    env = make_env(name)
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    s2 = jax.jit(env.step)(s, onehot(RIGHT))
    for a, b in zip(jax.tree_util.tree_leaves(s), jax.tree_util.tree_leaves(s2)):
        assert a.dtype == b.dtype and a.shape == b.shape and not a.weak_type
    assert env.discrete_actions and env.action_size == 5 and env.observation_size == 2
    assert s.obs.shape == (2,) and np.all(np.abs(np.asarray(s.obs)) <= 1.0)


def test_grid7_moves_and_walls():
    env = make_env("grid7")
    s = jax.jit(env.reset)(jax.random.PRNGKey(3))
    np.testing.assert_array_equal(np.asarray(s.pipeline_state), [3, 3])
    np.testing.assert_allclose(np.asarray(s.obs), [0.0, 0.0])
    assert env.episode_length == 10 and env.distance_scale == 6.0
    assert tuple(env.view_low) == (0, 0) and tuple(env.view_high) == (6, 6)
    np.testing.assert_array_equal(run_actions(env, (3, 3), [UP, UP, RIGHT, STAY]), [4, 5])
    np.testing.assert_array_equal(run_actions(env, (3, 3), [UP] * 5 + [LEFT] * 5), [0, 6])  # clipped
    np.testing.assert_array_equal(run_actions(env, (3, 3), [DOWN] * 9 + [RIGHT]), [4, 0])
    img = jax.jit(lambda v: env.render_goal(v, "image"))(np.array([0.0, 0.0], np.float32))
    assert img.shape == (50, 50, 3)
    row, col = np.unravel_index(np.asarray(img).sum(-1).argmin(), (50, 50))
    assert row > 42 and col < 7  # cell (0, 0) is drawn bottom left


def test_fourrooms_codes_sets_and_success():
    env = make_env("fourrooms")
    cells = {"blue": (2, 8), "green": (1, 1), "orange": (9, 3), "magenta": (8, 9)}
    code_and_room = jax.jit(lambda v: (env.render_goal(v, "code"), env.room_of(v)))
    for room, cell in cells.items():
        code, room_of = code_and_room(np.asarray(cell, np.float32))
        np.testing.assert_array_equal(np.asarray(code), ROOM_CODES[room])
        assert int(room_of) == ROOMS.index(room)
    assert ROOM_CODES == {"blue": (1, 0), "green": (0, 0), "orange": (0, 1), "magenta": (1, 1)}
    # hub cells: centre lines count to the lower / left side (documented in envs/gridworld.py)
    hub = {(5, 5): (0, 0), (4, 5): (0, 0), (5, 4): (0, 0), (6, 5): (0, 1), (5, 6): (1, 0)}
    for cell, code in hub.items():
        got, room_of = code_and_room(np.asarray(cell, np.float32))
        np.testing.assert_array_equal(np.asarray(got), code)
        assert int(room_of) == -1
    # every open cell renders 11 exactly when it lies in the magenta room
    open_cells = env.open_cells()
    codes, magenta = jax.jit(lambda c: (jax.vmap(lambda v: env.render_goal(v, "code"))(c), env.in_goal_set(c, "magenta")))(
        open_cells)
    is11 = np.all(np.asarray(codes) == 1, -1)
    magenta = np.asarray(magenta)
    np.testing.assert_array_equal(is11, magenta)
    assert magenta.sum() == 25 and len(open_cells) == 4 * 25 + 5
    for room in ROOMS:
        assert env.room_cells(room).shape == (25, 2)
    with pytest.raises(ValueError, match="no goal set"):
        env.in_goal_set(open_cells, "cyan")
    # success: the achieved cell lies in the goal's room
    goal = np.array([[8.0, 9.0], [8.0, 9.0], [8.0, 9.0], [1.0, 1.0], [1.0, 1.0], [5.0, 5.0]], np.float32)
    achieved = np.array([[6.0, 6.0], [10.0, 10.0], [6.0, 5.0], [4.0, 4.0], [4.0, 5.0], [5.0, 5.0]], np.float32)
    np.testing.assert_array_equal(np.asarray(jax.jit(env.success)(achieved, goal)), [True, True, False, True, False, False])
    assert env.has_success and env.goal_sets == ("magenta",)
    spec = env.goal_spec("code")
    assert spec.shape == (2,) and spec.kind == "vector" and spec.low == (0, 0) and spec.high == (1, 1)


def test_fourrooms_walls_block_movement():
    env = make_env("fourrooms")
    np.testing.assert_array_equal(env.start_cells(), [[5, 5]])
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(np.asarray(s.pipeline_state), [5, 5])
    np.testing.assert_allclose(np.asarray(s.obs), [0.0, 0.0], atol=1e-6)
    # from the hub centre: right to the east doorway, up into magenta, then up to the top wall
    np.testing.assert_array_equal(run_actions(env, (5, 5), [RIGHT, UP] + [UP] * 6), [6, 10])
    # from the east doorway, right is the wall cell (7, 5): blocked
    np.testing.assert_array_equal(run_actions(env, (6, 5), [RIGHT, RIGHT]), [6, 5])
    # from the north doorway, up is the wall cell (5, 7)
    np.testing.assert_array_equal(run_actions(env, (5, 6), [UP, UP]), [5, 6])
    # inside blue, walking right along y = 8 stops at the wall column x = 5
    np.testing.assert_array_equal(run_actions(env, (1, 8), [RIGHT] * 6), [4, 8])
    # inside green, down and left stop at the grid's edge
    np.testing.assert_array_equal(run_actions(env, (2, 2), [DOWN] * 4 + [LEFT] * 4), [0, 0])
    # green -> west doorway -> hub -> east doorway -> orange
    np.testing.assert_array_equal(run_actions(env, (4, 4), [UP, RIGHT, RIGHT, DOWN, DOWN]), [6, 3])
    # each room is 2 steps from the start, by either of its two doorways
    routes = {"blue": ([UP, LEFT], [LEFT, UP]), "magenta": ([UP, RIGHT], [RIGHT, UP]),
              "green": ([DOWN, LEFT], [LEFT, DOWN]), "orange": ([DOWN, RIGHT], [RIGHT, DOWN])}
    room_of = jax.jit(env.room_of)
    for room, ways in routes.items():
        for acts in ways:
            end = run_actions(env, (5, 5), acts)
            assert int(room_of(end)) == ROOMS.index(room), (room, acts, end)
            assert int(room_of(run_actions(env, (5, 5), acts[:1]))) == -1  # a doorway


def test_fourrooms_eval_tasks_balanced():
    env = make_env("fourrooms")
    s0, goals, rooms = jax.jit(lambda k: (lambda s0, g: (s0, g, env.room_of(g)))(*env.eval_tasks(k, 40)))(jax.random.PRNGKey(0))
    rooms = np.asarray(rooms)
    np.testing.assert_array_equal(np.bincount(rooms, minlength=4), [10, 10, 10, 10])
    np.testing.assert_array_equal(np.asarray(s0.pipeline_state), np.full((40, 2), 5.0))
    in_magenta = jax.jit(lambda k: env.in_goal_set(env.eval_tasks(k, 12, "magenta")[1], "magenta"))(jax.random.PRNGKey(1))
    assert np.all(np.asarray(in_magenta))
    with pytest.raises(ValueError, match="no goal set"):
        env.eval_tasks(jax.random.PRNGKey(0), 4, "cyan")


def test_presets_are_valid_configs():
    for name in ("grid7", "fourrooms"):
        cfg = preset(name)
        assert cfg.env == name
    assert preset("fourrooms").num_skills == 8 and preset("fourrooms").sac.alpha == 1.0


# -- GPIM on the gridworlds ----------------------------------------------------------------------


def test_gpim_train_step_grid7():
    cfg = tiny_config(env="grid7", num_envs=8, buffer_size=400)
    env = make_env("grid7")
    gpim = GPIM(cfg, env)
    # an all-zero state of the right structure (uniform policies, empty buffers) saves compiling
    # init (~8 s of CPU); the fourrooms test below starts from the real init_state
    shapes = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))
    state = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes)  # (host zeros: no compiles)
    state = state.replace(key=jax.random.PRNGKey(0))
    state, metrics = jax.jit(make_train_step(cfg, env))(state)
    assert int(state.train_steps) == 1 and int(state.env_steps) == 2 * 8 * 10
    assert int(state.theta.steps) == cfg.updates_per_step
    assert all(np.isfinite(float(v)) for v in metrics.values())
    views = np.asarray(state.mu_buffer.data["next_view"])[: int(state.mu_buffer.size)]
    assert views.shape == (8 * 10, 2)
    np.testing.assert_array_equal(views, np.round(views))
    assert views.min() >= 0 and views.max() <= 6


def test_gpim_fourrooms_holdout_never_trains_theta_on_magenta():
    num_envs, T = 64, 10
    cfg = tiny_config(env="fourrooms", num_envs=num_envs, buffer_size=num_envs * T, holdout_goals="magenta")
    env = make_env("fourrooms")
    gpim = GPIM(cfg, env)
    state, metrics = jax.jit(gpim.train_step)(init_state(cfg, env))
    assert int(state.train_steps) == 1
    assert all(np.isfinite(float(v)) for v in metrics.values())
    # the test means something: π_μ ended some episodes in the magenta room
    mu_final = np.asarray(state.mu_buffer.data["next_view"]).reshape(T, num_envs, 2)[-1]
    theta_goals = np.asarray(state.theta_buffer.data["goal_view"])
    in_magenta, theta_in_magenta, codes = map(np.asarray, jax.jit(lambda mu_final, theta_goals: (
        env.in_goal_set(mu_final, "magenta"), env.in_goal_set(theta_goals, "magenta"), gpim.render(theta_goals)))(
        mu_final, theta_goals))
    assert 0 < in_magenta.sum() < num_envs
    # ... yet no goal of π_θ lies in magenta or renders to the code 11
    assert int(state.theta_buffer.size) == num_envs * T
    assert not bool(theta_in_magenta.any())
    assert codes.shape == (num_envs * T, 2)
    assert not np.any(np.all(codes == 1.0, -1))
    # π_θ's goals are π_μ's final views, the held-out ones replaced by others of the same batch
    theta_first = theta_goals.reshape(T, num_envs, 2)[0]
    np.testing.assert_array_equal(theta_first[~in_magenta], np.asarray(mu_final)[~in_magenta])
    others = {tuple(v) for v in np.asarray(mu_final)[~in_magenta]}
    assert all(tuple(v) in others for v in theta_first[in_magenta])
