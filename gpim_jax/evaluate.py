"""Evaluation: metric I (final-state distance), metric II (trajectory-average distance) and Δr.

Distances are the env's ``goal_distance`` (L2 in goal-view space over ``distance_scale`` unless
the env says otherwise; :func:`final_distance` and :func:`trajectory_distance` are that default
written out). π_θ acts
deterministically (the tanh of its mean) from s̃_0 ~ p_0. Goal g_t is compared with the state
π_θ reaches by acting on it, s̃_{t+1} — the state its reward r̃_t = log q_φ(ω|s̃_{t+1}) scores.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from gpim_jax.train_step import GPIM, GPIMState


def final_distance(achieved: jax.Array, goals: jax.Array, scale: float) -> jax.Array:
    """Metric I per goal. ``achieved``: ``[N, T, d]`` views s̃_1..s̃_T; ``goals``: ``[N, d]``
    or ``[N, T, d]`` (then its last step is the final goal)."""
    goal = goals if goals.ndim == 2 else goals[:, -1]
    return jnp.linalg.norm(achieved[:, -1] - goal, axis=-1) / scale


def trajectory_distance(achieved: jax.Array, goals: jax.Array, scale: float) -> jax.Array:
    """Metric II per goal: (1/T) Σ_t ‖s̃_{t+1} − g_t‖ / scale; a ``[N, d]`` goal is held for all t."""
    goals = goals if goals.ndim == 3 else jnp.broadcast_to(goals[:, None], achieved.shape)
    return jnp.mean(jnp.linalg.norm(achieved - goals, axis=-1), axis=-1) / scale


def make_evaluate(gpim: GPIM):
    """``evaluate(state, goal_views, key, s0=None) -> dict`` for goals ``[N, d]`` (final-state
    goals) or ``[N, T, d]`` (trajectory goals; requires ``goal_mode='trajectory'``), from fresh
    initial states or the given ``s0`` (a batch of N env states, e.g. from ``env.eval_tasks``).
    Distances are the env's (``env.goal_distance``); ``success`` is there where the env defines
    one. Jitted."""
    env = gpim.env

    def evaluate(state: GPIMState, goal_views: jax.Array, key: jax.Array, s0=None):
        tm_views = goal_views if goal_views.ndim == 2 else jnp.swapaxes(goal_views, 0, 1)  # [T, N, d]
        traj = gpim.rollout_theta(state.theta.params, tm_views, key, deterministic=True, s0=s0)
        achieved = jnp.swapaxes(traj.next_view, 0, 1)  # [N, T, d]
        held = goal_views if goal_views.ndim == 3 else jnp.broadcast_to(goal_views[:, None], achieved.shape)
        per_step = env.goal_distance(achieved, held)  # [N, T]
        out = {"final": per_step[:, -1], "trajectory": per_step.mean(-1), "achieved": achieved}
        if env.has_success:
            out["success"] = env.success(achieved[:, -1], held[:, -1])
        return out

    return jax.jit(evaluate)


def make_evaluate_skills(gpim: GPIM, num_goals: int):
    """Δr on goals π_μ renders: roll π_μ (deterministic) for random skills, then π_θ on its goals.
    Returns per-goal distances (metric I in final mode, metric II in trajectory mode)."""

    def evaluate(state: GPIMState, key: jax.Array):
        k_skill, k_mu, k_theta = jax.random.split(key, 3)
        skill = jax.random.randint(k_skill, (num_goals,), 0, gpim.config.num_skills)
        mu_traj = gpim.rollout_mu(state.mu.params, skill, k_mu, deterministic=True)
        goal_views = gpim.goal_views_from(mu_traj)
        theta_traj = gpim.rollout_theta(state.theta.params, goal_views, k_theta, deterministic=True)
        return gpim.goal_distance(theta_traj, goal_views)

    return jax.jit(evaluate)


def uniform_goal_views(gpim: GPIM, key: jax.Array, n: int) -> jax.Array:
    """N goals drawn uniformly from the env's goal space (not from π_μ)."""
    return gpim.env.sample_goal_views(key, n)


def eval_tasks(gpim: GPIM, key: jax.Array, n: int, goal_set=None):
    """``(s0, goal_views)``: N evaluation tasks of the env (initial states and goals)."""
    return jax.jit(lambda k: gpim.env.eval_tasks(k, n, goal_set))(key)
