"""disc.time_input: q_φ(ω|s_{t+1}, t+1) — skills that visit the same states in another order are
told apart, so π_θ's reward asks for the goal trajectory's timing."""

import jax
import jax.numpy as jnp
import numpy as np

from envs import make_env
from gpim_jax.config import DiscConfig
from gpim_jax.train_step import GPIM, init_state, make_train_step
from tests.conftest import tiny_config


def gpim_for(time_input: bool) -> GPIM:
    cfg = tiny_config(goal_mode="trajectory", disc=DiscConfig(time_input=time_input, lr=1e-2))
    return GPIM(cfg, make_env("nav2d"))


def test_disc_view_appends_the_step_index():
    g = gpim_for(True)
    views = jnp.zeros((g.T, 3, 2))
    dv = g.disc_view(views)  # time-major: t = 1..T
    assert dv.shape == (g.T, 3, 3)
    np.testing.assert_array_equal(np.asarray(dv[:, 0, -1]), np.arange(1, g.T + 1))
    np.testing.assert_array_equal(np.asarray(g.disc_view(views[0], jnp.array([2, 5, 7]))[:, -1]), [2, 5, 7])
    assert gpim_for(False).disc_view(views) is views
    assert len(g.disc.view_low) == 3 and g.disc.view_high[-1] == g.T


def test_order_is_discriminable_only_with_time():
    """Skill 0 is at A at t = 1 and at B at t = 2; skill 1 the other way round. Without the time
    q_φ cannot beat chance (0.5); with it, it becomes certain."""
    a, b = jnp.array([2.0, 2.0]), jnp.array([8.0, 8.0])
    views = jnp.stack([a, b, b, a])
    t = jnp.array([1, 2, 1, 2])
    skill = jnp.array([0, 0, 1, 1])
    acc = {}
    for on in (False, True):
        g = gpim_for(on)
        st = g.disc.init(jax.random.PRNGKey(0))
        step = jax.jit(lambda s, g=g, on=on: g.disc.update(s, g.disc_view(views, t) if on else views, skill))
        for _ in range(300):
            st, m = step(st)
        acc[on] = float(m["disc_accuracy"])
        if on:
            r = g.disc.reward(st.params, g.disc_view(views, t), skill)
            assert float(r.min()) > np.log(2) - 0.1  # near log K: certain
    assert acc[True] == 1.0 and acc[False] <= 0.5


def test_a_train_step_with_time_input_stores_t_and_is_finite():
    cfg = tiny_config(goal_mode="trajectory", disc=DiscConfig(time_input=True))
    env = make_env("nav2d")
    state = init_state(cfg, env)
    state, m = jax.jit(make_train_step(cfg, env))(state)
    assert all(np.isfinite(float(v)) for v in m.values())
    t = np.asarray(state.mu_buffer.data["t"][: int(state.mu_buffer.size)])
    assert t.min() == 1 and t.max() == make_env("nav2d").episode_length


def test_skill_oracle_is_zero_on_its_own_rollouts_and_positive_from_fresh_starts():
    """experiments.mujoco's skill_oracle row: π_μ re-run with each goal's skill. From the goals'
    own initial states it reproduces them exactly (0); from fresh s_0 (start noise) it does not."""
    from experiments.mujoco import goal_skills, pi_mu_views, skill_oracle_distance

    g = gpim_for(False)
    state = init_state(g.config, g.env)
    skill, key = goal_skills(g, 8)
    goals = pi_mu_views(g, state, skill, key)
    assert goals.shape == (8, g.T, 2)
    np.testing.assert_allclose(skill_oracle_distance(g, state, goals, skill, key=key), 0.0, atol=1e-6)
    fresh = skill_oracle_distance(g, state, goals, skill)
    assert fresh.shape == (8,) and float(fresh.min()) > 0.0
    # other skills from the goals' own starts do not reproduce them: the row really uses ω
    wrong = skill_oracle_distance(g, state, goals, (skill + 1) % g.config.num_skills, key=key)
    assert float(wrong.min()) > 0.0
