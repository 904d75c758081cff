"""Fetch follows the two user-specified curves (issue 4, item 3; the paper's Fig. 5 f).

    python -m gpim_jax train --env fetch --run-dir RUN          # the CPU preset (~20 min here)
    python -m experiments.fetch --run-dir RUN [--out DIR]

For each curve of :mod:`experiments.fetch_curves` (spiral and helix, ``[1, 100, 3]`` gripper
positions, fitted into two boxes around the start: ``workspace``, ±0.3/0.3/0.25 m, and
``skill``, ±0.6/0.6/0.5 m, about the region π_μ's skills cover; ``fetch_curves`` says why) π_θ
of the trained run is conditioned on the rendered goals g_0..g_99 and rolled deterministically
from the env's initial state. Reported per curve (with the median step of the goal curve):
metric II (the trajectory average of ‖s̃_{t+1} − g_t‖ / distance_scale) and the final-step
distance, beside the same for uniform random actions and for a policy that does not move (the
gripper stays at its start). Writes ``fetch_curves.json`` (both scales, and how far π_μ's own
skills reach from the start), ``fetch_curves.png`` (workspace scale) and ``fetch_curves_skill.png``
(goal and achieved x, y, z against t, and the x-y path) into ``--out`` (default: the run
directory).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from experiments.fetch_curves import SCALES, goal_curves
from experiments.mujoco import goal_skills, pi_mu_views, random_policy_distance
from gpim_jax.evaluate import make_evaluate
from gpim_jax.train import load_run


def still_distance(env, goals: np.ndarray, key) -> np.ndarray:
    """Metric II per goal of a gripper that stays at its initial position."""
    s0 = jax.vmap(env.reset)(jax.random.split(key, goals.shape[0]))
    start = np.asarray(jax.vmap(env.goal_view)(s0))[:, None]  # [N, 1, 3]
    return np.asarray(env.goal_distance(jnp.asarray(start), jnp.asarray(goals)).mean(-1))


def median_steps(views: np.ndarray) -> np.ndarray:
    """``[n, T, 3]`` trajectories -> ``[n]``: each one's median step length ‖v_{t+1} − v_t‖."""
    return np.median(np.linalg.norm(np.diff(np.asarray(views), axis=1), axis=-1), axis=1)


def plot(path: Path, curves: dict, achieved: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(curves), 4, figsize=(15, 3.4 * len(curves)), squeeze=False)
    for row, name in enumerate(curves):
        g, a = curves[name][0], achieved[name][0]  # [T, 3]
        t = np.arange(g.shape[0])
        for j, lab in enumerate("xyz"):
            ax = axes[row, j]
            ax.plot(t, g[:, j], "k--", label="goal")
            ax.plot(t, a[:, j], "C3", label="π_θ")
            ax.set_title(f"{name}: {lab}")
            ax.set_xlabel("t")
            ax.grid(alpha=0.3)
        ax = axes[row, 3]
        ax.plot(g[:, 0], g[:, 1], "k--", label="goal")
        ax.plot(a[:, 0], a[:, 1], "C3", label="π_θ")
        ax.set_title(f"{name}: x-y path")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        axes[row, 0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    gpim, state = load_run(args.run_dir)
    env = gpim.env
    if env.name != "fetch" or not gpim.trajectory_goals:
        raise SystemExit(f"{args.run_dir} is a {env.name!r} run with {gpim.config.goal_mode} goals; need fetch, trajectory")
    out = Path(args.out or args.run_dir)
    out.mkdir(parents=True, exist_ok=True)
    evaluate = make_evaluate(gpim)
    skill, key = goal_skills(gpim)
    mu_views = pi_mu_views(gpim, state, skill, key)  # [50, T, 3]
    offsets = np.abs(mu_views - np.asarray(env.initial_grip)).max(1)  # [50, 3]
    result = {"run_dir": str(args.run_dir), "env_steps": int(state.env_steps),
              # how far π_μ's skills go: the median over 50 goal trajectories of the largest |offset| from p_0
              "pi_mu_reach_median_m": np.median(offsets, 0).round(4).tolist(),
              # and how fast: the median length of one step of those goal trajectories
              "pi_mu_median_step_m": round(float(np.median(median_steps(mu_views))), 4)}
    print("π_μ's reach from p_0 (median of 50 goal trajectories' largest |offset|, m):",
          result["pi_mu_reach_median_m"], "; median step (m):", result["pi_mu_median_step_m"])
    for scale, key_name, png in (("workspace", "curves", "fetch_curves.png"), ("skill", "curves_skill_scale", "fetch_curves_skill.png")):
        reach, _ = SCALES[scale]
        curves = {name: g for name, (g, _) in goal_curves(env.initial_grip, scale).items()}
        result[key_name] = {}
        achieved = {}
        for name, g in curves.items():
            env.validate_goal_views(g, trajectory=True)
            r = evaluate(state, jnp.asarray(g), jax.random.PRNGKey(args.seed))
            achieved[name] = np.asarray(r["achieved"])
            result[key_name][name] = {
                "reach_m": reach.tolist(),
                "goal_median_step_m": round(float(median_steps(g)[0]), 4),
                "gpim_metric_II": float(np.asarray(r["trajectory"]).mean()),
                "gpim_final": float(np.asarray(r["final"]).mean()),
                "random_metric_II": float(random_policy_distance(gpim, g).mean()),
                "still_metric_II": float(still_distance(env, g, jax.random.PRNGKey(args.seed)).mean()),
            }
            print(scale, name, json.dumps(result[key_name][name]), flush=True)
        result["mean_gpim_metric_II" + ("" if scale == "workspace" else "_skill_scale")] = float(
            np.mean([c["gpim_metric_II"] for c in result[key_name].values()]))
        plot(out / png, curves, achieved)
    (out / "fetch_curves.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
