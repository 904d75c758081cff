import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from envs.nav2d import pixel_of
from gpim_jax.evaluate import final_distance, trajectory_distance


@pytest.fixture(scope="module")
def env():
    return make_env("nav2d")


def test_render_deterministic_and_blob_at_state(env):
    render = jax.jit(lambda v: env.render_goal(v, "image"))
    for pos in [(5.0, 5.0), (1.3, 8.7), (9.9, 0.2), (0.0, 0.0), (7.25, 3.1)]:
        p = jnp.asarray(pos)
        a, b = np.asarray(render(p)), np.asarray(render(p))
        assert a.shape == (50, 50, 3) and a.dtype == np.float32
        np.testing.assert_array_equal(a, b)
        assert a.min() >= 0.0 and a.max() <= 1.0
        darkness = (1.0 - a).sum(-1)  # white background, coloured blob
        row, col = np.unravel_index(np.argmax(darkness), darkness.shape)
        want = tuple(int(x) for x in pixel_of(p, 10.0))
        assert abs(row - want[0]) <= 1 and abs(col - want[1]) <= 1, (pos, (row, col), want)
    # different states give different goals; far corners leave the opposite corner blank
    img = np.asarray(render(jnp.array([0.5, 9.5])))  # top-left
    assert (1.0 - img[:5, :5]).sum() > 1.0 and np.allclose(img[-5:, -5:], 1.0, atol=1e-4)


def test_state_render_is_the_position(env):
    v = jnp.array([2.5, 7.0])
    np.testing.assert_array_equal(np.asarray(env.render_goal(v, "state")), np.asarray(v))


def test_reset_step_dtypes_and_walls(env):
    s = env.reset(jax.random.PRNGKey(0))
    assert all(x.dtype in (jnp.float32,) and not getattr(x, "weak_type", False)
               for x in jax.tree_util.tree_leaves(s))
    assert np.all(np.abs(np.asarray(env.goal_view(s)) - 5.0) <= 0.1)
    for _ in range(10):
        s = env.step(s, jnp.array([1.0, -1.0]))
    np.testing.assert_allclose(np.asarray(env.goal_view(s)), [10.0, 0.0], atol=1e-6)  # clipped at walls
    s2 = env.step(s, jnp.array([5.0, 5.0]))  # actions clip to [-1, 1]
    np.testing.assert_allclose(np.asarray(env.goal_view(s2)), [10.0, 1.0], atol=1e-6)


def test_metric_one_and_two_hand_computed():
    # two goals, T = 3, d = 2
    achieved = jnp.array(
        [[[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]],
         [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]]
    )
    goals = jnp.array([[6.0, 8.0], [4.0, 5.0]])
    # metric I: final state vs goal: 0 and 5; normalised by 10
    np.testing.assert_allclose(np.asarray(final_distance(achieved, goals, 10.0)), [0.0, 0.5], atol=1e-6)
    # metric II with a held goal: mean(10, 5, 0)/10 = 0.5 and mean(5, 5, 5)/10 = 0.5
    np.testing.assert_allclose(np.asarray(trajectory_distance(achieved, goals, 10.0)), [0.5, 0.5], atol=1e-6)
    # metric II with a goal trajectory: distances (0, 0, 0) and (1, 2, 3)
    goal_traj = jnp.array(
        [[[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]],
         [[1.0, 2.0], [1.0, 3.0], [4.0, 1.0]]]
    )
    np.testing.assert_allclose(np.asarray(trajectory_distance(achieved, goal_traj, 2.0)), [0.0, 1.0], atol=1e-6)
    # metric I of a goal trajectory uses its last step: 0 and 3
    np.testing.assert_allclose(np.asarray(final_distance(achieved, goal_traj, 1.0)), [0.0, 3.0], atol=1e-6)


def test_goal_validation(env):
    env.validate_goal_views(np.full((3, 2), 5.0), trajectory=False)
    with pytest.raises(ValueError, match="shape"):
        env.validate_goal_views(np.zeros((3, 3)), trajectory=False)
    with pytest.raises(ValueError, match="shape"):
        env.validate_goal_views(np.zeros((3, 2)), trajectory=True)
    with pytest.raises(ValueError, match="outside"):
        env.validate_goal_views(np.full((3, 2), 11.0), trajectory=False)
