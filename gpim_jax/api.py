"""High-level helpers behind the CLI, usable from Python as well."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from gpim_jax import checkpoint
from gpim_jax.evaluate import make_evaluate
from gpim_jax.train import build, abstract_state


def load_goal_file(path: str | Path) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no goal file at {path}")
    try:
        goals = np.load(path, allow_pickle=False)
    except Exception as e:
        raise ValueError(f"{path} is not a readable .npy array: {str(e).splitlines()[0]}") from None
    if not np.issubdtype(goals.dtype, np.number):
        raise ValueError(f"{path} holds {goals.dtype} values, not numbers")
    return goals.astype(np.float32)


def evaluate_goal_file(run_dir: str | Path, goals_path: str | Path, seed: int = 0) -> dict:
    """Load a run, check the goal states, render them, run π_θ; return the result dict.

    All input checks (run dir, config, checkpoint presence, goal shape and range) happen
    before anything is compiled or restored.
    """
    run_dir = Path(run_dir)
    config = checkpoint.read_config(run_dir)
    gpim = build(config)
    if checkpoint.latest_step(run_dir) is None:
        raise checkpoint.CheckpointError(f"run directory {run_dir} has no checkpoint")
    goals = load_goal_file(goals_path)
    gpim.env.validate_goal_views(goals, trajectory=gpim.trajectory_goals)
    state = checkpoint.restore(run_dir, abstract_state(gpim))
    r = make_evaluate(gpim)(state, jax.numpy.asarray(goals), jax.random.PRNGKey(seed))
    per_goal = np.asarray(r["trajectory"] if gpim.trajectory_goals else r["final"])
    return {
        "env": config.env,
        "goal_render": gpim.render_mode,
        "goal_mode": config.goal_mode,
        "n_goals": int(goals.shape[0]),
        "train_steps": int(state.train_steps),
        "env_steps": int(state.env_steps),
        "metric": "II (trajectory average)" if gpim.trajectory_goals else "I (final state)",
        "mean_normalized_distance": float(per_goal.mean()),
        "mean_final_distance": float(np.asarray(r["final"]).mean()),
        "mean_trajectory_distance": float(np.asarray(r["trajectory"]).mean()),
        "per_goal_normalized_distance": [round(float(x), 5) for x in per_goal],
    }
