"""End-to-end learning: GPIM on nav2d with a small config and a fixed seed (~30 s on CPU)."""

import jax
import pytest

from envs import make_env
from gpim_jax.config import GPIMConfig, SACConfig
from gpim_jax.evaluate import make_evaluate_skills
from gpim_jax.train_step import GPIM, init_state, make_train_call


def _delta_r_after(theta_reward: str, calls: int = 6):
    env = make_env("nav2d")
    cfg = GPIMConfig(
        num_skills=4, num_envs=16, updates_per_step=32, buffer_size=5000, goal_render="state",
        steps_per_call=10, sac=SACConfig(hidden=64, batch_size=64), theta_reward=theta_reward,
    )
    gpim = GPIM(cfg, env)
    state = init_state(cfg, env)
    call = make_train_call(cfg, env)
    delta_r = make_evaluate_skills(gpim, 64)  # π_θ's distance to the goals π_μ renders
    before = float(delta_r(state, jax.random.PRNGKey(1)).mean())
    for _ in range(calls):
        state, metrics = call(state)
    return before, float(delta_r(state, jax.random.PRNGKey(1)).mean()), metrics


@pytest.mark.parametrize("theta_reward", ["discriminator", "constant"])
def test_q_phi_teaches_pi_theta(theta_reward):
    before, after, metrics = _delta_r_after(theta_reward)
    assert float(metrics["disc_accuracy"]) > 0.95  # π_μ found 4 distinguishable skills either way
    if theta_reward == "discriminator":
        assert before > 0.5 and after < 0.2, (before, after)  # measured: 0.79 -> 0.13
    else:
        assert after > 0.4, (before, after)  # measured: 0.68 — no q_φ, no goal reaching
