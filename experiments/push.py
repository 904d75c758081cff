"""GPIM on object manipulation (envs/push.py): train, then compare π_θ with a random and a
do-nothing policy on the same 50 evaluation tasks.

    nice -n 5 .venv/bin/python -m experiments.push                      # the env's CPU preset
    nice -n 5 .venv/bin/python -m experiments.push --overrides '{"num_skills": 32}' --tag k32

Writes the run directory under ``runs/push/<tag>`` (checkpoints, history) and, under
``experiments/results/push/`` (``--out``), ``results.json`` (``<tag>_results.json`` unless the
tag is ``default``), ``curve.png`` and a copy of ``history.jsonl``.

The figure reported is the mean normalised distance (distance / 10) of the goal's block to the
goal position after T = 20 steps, over the run's 50 fixed evaluation tasks (``env.eval_tasks``
through ``gpim_jax.train.eval_goal_tasks``), π_θ deterministic.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gpim_jax.config import preset, with_overrides
from gpim_jax.evaluate import make_evaluate
from gpim_jax.rollout import rollout
from gpim_jax.train import eval_goal_tasks, load_run, train


def baseline(env, s0, goal_views, kind: str, key) -> dict:
    """Roll a ``random`` (uniform actions) or ``nothing`` (zero actions) policy on the tasks."""
    n = goal_views.shape[0]

    def policy(obs, t, k):
        if kind == "random":
            return jax.random.uniform(k, (n, env.action_size), minval=-1.0, maxval=1.0)
        return jnp.zeros((n, env.action_size))

    _, traj = jax.jit(lambda s, k: rollout(env, s, policy, k, env.episode_length))(s0, key)
    final = traj.next_view[-1]
    return per_task(env, final, goal_views, jax.vmap(env.goal_view)(s0))


def per_task(env, final_views, goal_views, start_views) -> dict:
    """Distance, success, and which block moved (by how far each slot's block went), per task."""
    d = np.asarray(env.goal_distance(final_views, goal_views))
    succ = np.asarray(env.success(final_views, goal_views))
    went = np.linalg.norm(np.asarray(env._slots(final_views))[..., 1:3] - np.asarray(env._slots(start_views))[..., 1:3], axis=-1)
    right_block = went.argmax(-1) == np.asarray(env.goal_slot(goal_views))
    moved = went.max(-1) > 1e-3
    return {
        "mean_normalized_distance": float(d.mean()),
        "std_normalized_distance": float(d.std()),
        "success_rate": float(succ.mean()),
        "target_block_moved_most": float((right_block & moved).mean()),
        "mean_target_block_travel": float(went[np.arange(len(d)), np.asarray(env.goal_slot(goal_views))].mean()),
        "any_block_moved": float(moved.mean()),
        "per_goal": [round(float(x), 4) for x in d],
    }


def plot(history, gpim_final, rnd, nothing, out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ev = [r for r in history if "eval_distance" in r]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot([r["env_steps"] for r in ev], [r["eval_distance"] for r in ev], marker="o", ms=3,
            label="GPIM π_θ (deterministic), 50 eval tasks")
    ax.plot([r["env_steps"] for r in history], [r["delta_r"] for r in history], alpha=0.4,
            label="Δr, training rollouts (π_μ's goals)")
    ax.axhline(rnd, color="tab:red", ls="--", label=f"random policy ({rnd:.3f})")
    ax.axhline(nothing, color="gray", ls=":", label=f"do-nothing policy ({nothing:.3f})")
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("normalised distance of target block to goal")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: final {gpim_final:.3f}")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--overrides", default="{}", help="GPIMConfig overrides of the push preset (JSON)")
    ap.add_argument("--tag", default="default")
    ap.add_argument("--runs", default="runs/push")
    ap.add_argument("--out", default="experiments/results/push")
    args = ap.parse_args(argv)
    command = "nice -n 5 .venv/bin/python -m experiments.push " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))

    overrides = json.loads(args.overrides)
    cfg = with_overrides(preset("push"), overrides)
    run_dir = Path(args.runs) / args.tag
    if run_dir.exists():
        shutil.rmtree(run_dir)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.time()
    summary = train(cfg, run_dir)
    wall = time.time() - t0

    gpim, state = load_run(run_dir)
    env = gpim.env
    s0, goal_views = eval_goal_tasks(gpim)  # the same 50 tasks as the training curve
    key = jax.random.PRNGKey(12345)
    r = make_evaluate(gpim)(state, goal_views, key, s0)
    gp = per_task(env, r["achieved"][:, -1], goal_views, jax.vmap(env.goal_view)(s0))
    rnd = baseline(env, s0, goal_views, "random", key)
    nothing = baseline(env, s0, goal_views, "nothing", key)

    history = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines() if line.strip()]
    suffix = "" if args.tag == "default" else f"{args.tag}_"
    plot(history, gp["mean_normalized_distance"], rnd["mean_normalized_distance"],
         nothing["mean_normalized_distance"], out / f"{suffix}curve.png", f"GPIM push ({args.tag})")
    shutil.copy(run_dir / "history.jsonl", out / f"{suffix}history.jsonl")

    results = {
        "command": command,
        "env": "push",
        "num_eval_tasks": int(goal_views.shape[0]),
        "metric": "mean over eval tasks of |target block - goal position| / 10 after T=20 steps",
        "gpim": gp,
        "random": rnd,
        "do_nothing": nothing,
        "env_steps": summary["env_steps"],
        "train_wall_s": summary["wall_s"],
        "total_wall_s": round(time.time() - t0, 1),
        "train_call_wall_s": round(wall, 1),
        "env_steps_per_s": summary["env_steps_per_s"],
        "curve": [{"env_steps": h["env_steps"], "eval_distance": h["eval_distance"],
                   "eval_success": h.get("eval_success"), "delta_r_eval": h.get("delta_r_eval")}
                  for h in history if "eval_distance" in h],
        "summary": summary,
        "overrides": overrides,
        "config": json.loads(cfg.to_json()),
        "device": f"CPU ({jax.devices()[0].platform}), shared 2 cores",
    }
    (out / f"{suffix}results.json").write_text(json.dumps(results, indent=2))
    print(json.dumps({k: (v["mean_normalized_distance"] if isinstance(v, dict) and "per_goal" in v else v)
                      for k, v in results.items() if k in ("gpim", "random", "do_nothing", "env_steps",
                                                           "train_wall_s")}))
    return results


if __name__ == "__main__":
    main()
