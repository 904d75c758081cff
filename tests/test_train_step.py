import jax
import jax.numpy as jnp
import numpy as np

from envs import make_env
from gpim_jax.config import DiscConfig
from gpim_jax.train_step import GPIM, init_state, make_train_step
from tests.conftest import tiny_config


def test_train_step_compiles_once_and_advances():
    cfg = tiny_config(goal_render="image")
    env = make_env("nav2d")
    traces = []
    step = make_train_step(cfg, env)

    def counted(state):
        traces.append(1)  # runs only while tracing
        return step(state)

    jitted = jax.jit(counted, donate_argnums=0)
    state = init_state(cfg, env)
    for _ in range(6):
        state, metrics = jitted(state)
    jax.block_until_ready(state)
    assert len(traces) == 1
    assert jitted._cache_size() == 1
    assert int(state.train_steps) == 6
    assert int(state.env_steps) == 6 * 2 * cfg.num_envs * env.episode_length
    # 6 steps x 4 envs x 20 steps = 480 transitions per policy: both 400-slot rings are full
    assert int(state.mu_buffer.size) == 400 and int(state.theta_buffer.size) == 400
    assert int(state.mu.steps) == 6 * cfg.updates_per_step == int(state.theta.steps)
    assert all(np.isfinite(float(v)) for v in metrics.values())


def test_theta_buffer_stores_goal_views_not_images():
    cfg = tiny_config(goal_render="image")
    gpim = GPIM(cfg, make_env("nav2d"))
    state = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))  # (shapes only: nothing to compile)
    assert state.theta_buffer.data["goal_view"].shape == (400, 2)
    assert all(x.size <= 400 * 4 for x in jax.tree_util.tree_leaves(state.theta_buffer.data))


def test_final_goals_are_rendered_from_mu_final_state():
    """In final mode every θ transition of an episode carries π_μ's last view as its goal."""
    cfg = tiny_config(goal_render="state", updates_per_step=0)
    gpim = GPIM(cfg, make_env("nav2d"))
    state = init_state(cfg, gpim.env)
    skill = jnp.arange(4) % cfg.num_skills
    mu_traj = gpim.rollout_mu(state.mu.params, skill, jax.random.PRNGKey(0))
    gv = gpim.goal_views_from(mu_traj)
    np.testing.assert_array_equal(np.asarray(gv), np.asarray(mu_traj.next_view[-1]))
    th = gpim.rollout_theta(state.theta.params, gv, jax.random.PRNGKey(1))
    items = gpim.theta_items(th, skill, gv)
    np.testing.assert_array_equal(np.asarray(items["goal_view"].reshape(20, 4, 2)[7]), np.asarray(gv))
    # θ's distance is measured on its own final state
    want = np.linalg.norm(np.asarray(th.next_view[-1]) - np.asarray(gv), axis=-1) / 10.0
    np.testing.assert_allclose(np.asarray(gpim.goal_distance(th, gv)), want, rtol=1e-6)


def test_constant_reward_ablation_gives_zero_theta_reward():
    cfg = tiny_config(goal_render="state", theta_reward="constant")
    env = make_env("nav2d")
    state, m = jax.jit(make_train_step(cfg, env))(init_state(cfg, env))
    assert float(m["theta/reward"]) == 0.0
    assert float(m["mu/rollout_reward"]) != 0.0


def test_l2_baseline_reward_is_minus_the_normalised_distance_to_the_goal():
    cfg = tiny_config(goal_render="state", theta_reward="l2")
    env = make_env("nav2d")
    gpim = GPIM(cfg, env)
    b = {"obs": jnp.zeros((3, env.observation_size)), "action": jnp.zeros((3, 2)), "done": jnp.zeros(3),
         "next_obs": jnp.zeros((3, env.observation_size)), "skill": jnp.zeros(3, jnp.int32),
         "next_view": jnp.array([[1.0, 1.0], [5.0, 5.0], [0.0, 0.0]]),
         "goal_view": jnp.array([[4.0, 5.0], [5.0, 5.0], [6.0, 8.0]])}
    tr = gpim.theta_batch(None, b)  # q_φ is not read
    np.testing.assert_allclose(np.asarray(tr.reward), [-0.5, 0.0, -1.0], atol=1e-6)


def test_posterior_reward_reads_the_goal_view_and_ignores_the_skill():
    """theta_reward "posterior": π_θ's batch reward is the discriminator's posterior reward of
    (next view, goal view), whatever skill label the transition carries; one train step (with
    time input) runs."""
    cfg = tiny_config(goal_render="state", theta_reward="posterior")
    env = make_env("nav2d")
    gpim = GPIM(cfg, env)
    state = init_state(cfg, env)
    nv = jnp.array([[1.0, 1.0], [5.0, 5.0], [9.0, 2.0]])
    gv = jnp.array([[4.0, 5.0], [5.0, 5.0], [6.0, 8.0]])
    b = {"obs": jnp.zeros((3, env.observation_size)), "action": jnp.zeros((3, 2)), "done": jnp.zeros(3),
         "next_obs": jnp.zeros((3, env.observation_size)), "next_view": nv, "goal_view": gv}
    r0 = gpim.theta_batch(state.disc.params, {**b, "skill": jnp.zeros(3, jnp.int32)}).reward
    r3 = gpim.theta_batch(state.disc.params, {**b, "skill": jnp.full(3, 3, jnp.int32)}).reward
    np.testing.assert_array_equal(np.asarray(r0), np.asarray(r3))
    np.testing.assert_allclose(np.asarray(r0), np.asarray(gpim.disc.posterior_reward(state.disc.params, nv, gv)),
                               rtol=1e-6)
    plain = GPIM(tiny_config(goal_render="state"), env).theta_batch(state.disc.params, {**b, "skill": jnp.zeros(3, jnp.int32)})
    assert not np.allclose(np.asarray(plain.reward), np.asarray(r0))
    # with disc.time_input and final goals, the goal's view is scored at its own step T, not at π_θ's t
    tcfg = tiny_config(goal_render="state", theta_reward="posterior", disc=DiscConfig(time_input=True))
    tg = GPIM(tcfg, env)
    tstate = init_state(tcfg, env)
    t = jnp.array([1, 5, 20], jnp.int32)
    r = tg.theta_batch(tstate.disc.params, {**b, "skill": jnp.zeros(3, jnp.int32), "t": t}).reward
    T = jnp.full(3, env.episode_length, jnp.int32)
    want = tg.disc.posterior_reward(tstate.disc.params, tg.disc_view(nv, t), tg.disc_view(gv, T))
    np.testing.assert_allclose(np.asarray(r), np.asarray(want), rtol=1e-6)
    wrong = tg.disc.posterior_reward(tstate.disc.params, tg.disc_view(nv, t), tg.disc_view(gv, t))
    assert not np.allclose(np.asarray(r), np.asarray(wrong))
    # one train step with the posterior reward (and time input) runs and stays finite
    _, m = jax.jit(make_train_step(tcfg, env))(tstate)
    assert all(np.isfinite(float(v)) for v in m.values())


def test_l2_state_baseline_reward_and_the_goal_states_it_reads():
    """theta_reward l2_state: r̃ = −‖s̃' − s'_g‖² / σ on whole observations, where s'_g is the
    observation g_t was rendered from: π_μ's s_{t+1} (lockstep and sequential rollouts alike)."""
    import pytest

    from gpim_jax.config import ConfigError

    env = make_env("nav2d")
    cfg = tiny_config(goal_render="state", goal_mode="trajectory", theta_reward="l2_state", l2_sigma=2.0,
                      updates_per_step=0)
    gpim = GPIM(cfg, env)
    b = {"obs": jnp.zeros((2, 2)), "action": jnp.zeros((2, 2)), "done": jnp.zeros(2), "skill": jnp.zeros(2, jnp.int32),
         "next_obs": jnp.array([[0.5, -0.5], [0.1, 0.2]]), "goal_obs": jnp.array([[-0.5, 1.5], [0.1, 0.2]]),
         "next_view": jnp.zeros((2, 2)), "goal_view": jnp.zeros((2, 2)), "next_goal_view": jnp.zeros((2, 2))}
    np.testing.assert_allclose(np.asarray(gpim.theta_batch(None, b).reward), [-(1 + 4) / 2.0, 0.0], atol=1e-6)
    for lockstep in ("on", "off"):
        g = GPIM(tiny_config(**{**cfg.__dict__, "lockstep_rollouts": lockstep}), env)
        state, _ = jax.jit(g.train_step)(init_state(g.config, env))
        data = state.theta_buffer.data
        n = int(state.theta_buffer.size)
        assert data["goal_obs"].shape == (cfg.buffer_capacity(g.T), env.observation_size) and n > 0
        # nav2d's obs is pos / 5 − 1 and its view is pos: each stored goal_obs is its goal_view's state
        np.testing.assert_allclose(np.asarray(data["goal_obs"][:n]), np.asarray(data["goal_view"][:n]) / 5.0 - 1.0,
                                   atol=1e-6)
    with pytest.raises(ConfigError, match="l2_state"):
        tiny_config(goal_render="state", theta_reward="l2_state")  # final goals
    with pytest.raises(ConfigError, match="l2_sigma"):
        tiny_config(goal_mode="trajectory", theta_reward="l2_state", l2_sigma=0.0)


def test_gpu_preset_applies_only_on_an_accelerator():
    from gpim_jax.config import preset

    cpu, gpu = preset("halfcheetah", accelerator=False), preset("halfcheetah", accelerator=True)
    assert cpu.goal_mode == gpu.goal_mode == "trajectory"
    assert gpu.num_envs >= 256 > cpu.num_envs and gpu.total_env_steps > cpu.total_env_steps
    assert preset("nav2d", accelerator=True) == preset("nav2d", accelerator=False)  # no GPU preset there
    assert preset("halfcheetah") == cpu  # this test runs on CPU
    # the CPU preset floors log q_φ; the GPU preset keeps its measured config (no floor); the
    # swimmer's floor was measured to change nothing and is not set
    assert cpu.disc.log_q_floor == -5.0 and gpu.disc.log_q_floor is None
    assert gpu.disc.lr == cpu.disc.lr and gpu.disc.hidden == cpu.disc.hidden == 256
    assert preset("swimmer", accelerator=False).disc.log_q_floor is None
    # the GPU preset is exactly the config whose item-2 figures the README reports (one GPU, so
    # the run wrote data_shards 1 where the preset says 0: one per device; and it ran before
    # sac.stacked_critic and sac.wide_first, whose stacked heads are the same function:
    # tests/test_stacked_critic.py, and before the parallel update order was the default: its
    # config.json reads back sequential; and before metrics_every 64, which learns the same:
    # tests/test_learn_draws.py)
    import dataclasses
    from pathlib import Path

    from gpim_jax.checkpoint import read_config

    def as_run(c):
        return dataclasses.replace(c, data_shards=1, parallel_disc=False, metrics_every=1,
                                   sac=dataclasses.replace(c.sac, stacked_critic=False, wide_first=False,
                                                           parallel_update=False))

    measured = read_config(Path(__file__).parent.parent / "experiments/results/halfcheetah/gpu_s37_time_input_h25")
    assert gpu.sac.stacked_critic and not measured.sac.stacked_critic
    assert as_run(gpu) == measured
    assert gpu.disc.time_input and gpu.theta_hindsight == 0.25 and not cpu.disc.time_input
    # the swimmer's GPU preset likewise is the config of its item-2 run (session 38)
    sw_cpu, sw_gpu = preset("swimmer", accelerator=False), preset("swimmer", accelerator=True)
    measured = read_config(Path(__file__).parent.parent / "experiments/results/swimmer/gpu_s38_time_input_h25_tb")
    assert as_run(sw_gpu) == measured
    assert sw_gpu.sac.target_bound == 400.0 and sw_cpu.sac.target_bound is None and not sw_cpu.disc.time_input


def test_overlapped_rollouts_follow_the_previous_steps_goals():
    """``overlap_rollouts``: π_θ follows the goals π_μ rendered one train step earlier, and both
    roll in one scan (the env steps count is unchanged)."""
    cfg = tiny_config(overlap_rollouts=True, updates_per_step=1)
    env = make_env("nav2d")
    B, T = cfg.num_envs, env.episode_length
    step = jax.jit(make_train_step(cfg, env))
    s0 = init_state(cfg, env)
    assert s0.pending_goal_views.shape == (B, env.view_size) and s0.pending_skill.shape == (B,)
    s1, m1 = step(s0)
    s2, _ = step(s1)
    for prev, cur in ((s0, s1), (s1, s2)):
        n = int(cur.theta_buffer.insert_pos)  # this step's T·B items end here (time-major)
        goals = np.asarray(cur.theta_buffer.data["goal_view"][n - T * B:n]).reshape(T, B, -1)
        skills = np.asarray(cur.theta_buffer.data["skill"][n - T * B:n]).reshape(T, B)
        np.testing.assert_array_equal(goals, np.broadcast_to(np.asarray(prev.pending_goal_views), goals.shape))
        np.testing.assert_array_equal(skills, np.broadcast_to(np.asarray(prev.pending_skill), skills.shape))
        # ... and the new pending goals are where this step's π_μ episodes ended (nav2d: all valid)
        mu_last = np.asarray(cur.mu_buffer.data["next_view"][n - B:n])
        np.testing.assert_array_equal(np.asarray(cur.pending_goal_views), mu_last)
    assert int(s2.env_steps) == 2 * 2 * B * T
    assert np.isfinite(float(m1["delta_r"]))
