"""GPIM on object manipulation (envs/push.py): train, then compare π_θ with a random and a
do-nothing policy on the same 50 evaluation tasks.

    nice -n 5 .venv/bin/python -m experiments.push                      # the env's CPU preset
    nice -n 5 .venv/bin/python -m experiments.push --overrides '{"num_skills": 32}' --tag k32

Writes the run directory under ``runs/push/<tag>`` (checkpoints, history) and, under
``experiments/results/push/`` (``--out``), ``results.json`` (``<tag>_results.json`` unless the
tag is ``default``), ``curve.png`` and a copy of ``history.jsonl``.

The figure reported is the mean normalised distance (distance / 10) of the goal's block to the
goal position after T = 20 steps, over the run's 50 fixed evaluation tasks (``env.eval_tasks``
through ``gpim_jax.train.eval_goal_tasks``), π_θ deterministic. Beside it, on the same tasks: a
random policy (uniform actions), a do-nothing policy (zero actions) and a scripted pusher that
knows the task (a reference for what 20 steps allow). ``q_reward_check`` compares the mean
reward q_φ gives π_μ's own rollouts with what it gives π_θ, the scripted pusher and doing
nothing on π_μ's goals from fresh layouts. ``--skip-train`` redoes this analysis on a finished run.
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

from gpim_jax.config import ConfigError, json_object, preset, with_overrides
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


def _unit(v):
    return v / (jnp.linalg.norm(v, axis=-1, keepdims=True) + 1e-6)


def scripted_views(env, s0, goal_views, max_turn: float = 1.0):
    """A scripted pusher that knows the task: walk at the goal's block (the nearer block where
    the layout lacks it), then push it toward the goal position, turning at most ``max_turn``
    radians a step so that the block stays ahead. A reference for what 20 steps allow, not a
    tuned controller. Returns the views ``[T, n, d]``."""
    goal = jax.vmap(lambda v: env.render_goal(v, "state"))(goal_views)
    p = goal[:, -2:]
    match = s0.pipeline_state["slots"] == env.goal_slot(goal_views)[:, None]

    def act(st):
        agent, blocks = st.pipeline_state["agent"], st.pipeline_state["blocks"]
        d = jnp.linalg.norm(blocks - agent[:, None], axis=-1)
        idx = jnp.where(match.any(-1), jnp.argmax(match, -1), jnp.argmin(d, -1))
        b = blocks[jnp.arange(idx.shape[0]), idx]
        to_goal = p - b
        left = jnp.linalg.norm(to_goal, axis=-1, keepdims=True)
        h, v = _unit(b - agent), _unit(to_goal)
        turn = (jnp.arctan2(v[:, 1], v[:, 0]) - jnp.arctan2(h[:, 1], h[:, 0]) + jnp.pi) % (2 * jnp.pi) - jnp.pi
        ang = jnp.arctan2(h[:, 1], h[:, 0]) + jnp.clip(turn, -max_turn, max_turn)
        push = jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1) * jnp.minimum(1.0, left)
        contact = jnp.linalg.norm(b - agent, axis=-1, keepdims=True) <= env.radius + 0.05
        a = jnp.where(contact, push, _unit(b - agent))
        return jnp.where(left < 0.1, 0.0, a)

    def step(st, _):
        nst = jax.vmap(env.step)(st, act(st))
        return nst, jax.vmap(env.goal_view)(nst)

    return jax.lax.scan(step, s0, None, length=env.episode_length)[1]


def reward_check(gpim, state, n: int = 512) -> dict:
    """Mean q_φ reward (log q_φ(ω|view) + log K, over the T steps) on goals that π_μ renders, for
    π_μ's own rollouts and, from fresh layouts (as π_θ trains), for π_θ, the scripted pusher and
    a do-nothing policy: does the reward prefer pushing the goal's block to its goal? The fresh
    layouts are ``env.reset_for_goal``'s, which hold the goal's block, as π_θ's do in training."""
    env = gpim.env
    k_skill, k_mu, k_reset, k_theta = jax.random.split(jax.random.PRNGKey(777), 4)
    skill = jax.random.randint(k_skill, (n,), 0, gpim.config.num_skills)
    mu = gpim.rollout_mu(state.mu.params, skill, k_mu)
    goals = gpim.goal_views_from(mu)
    s_fresh = jax.vmap(env.reset_for_goal)(jax.random.split(k_reset, n), goals)
    theta = gpim.rollout_theta(state.theta.params, goals, k_theta, s0=s_fresh)
    idle = jnp.broadcast_to(jax.vmap(env.goal_view)(s_fresh), mu.next_view.shape)

    def rew(views):
        return float(gpim.disc.reward(state.disc.params, views, skill[None]).mean())

    def dist(views):  # normalised distance of the goal's block to the goal after the last step
        return float(env.goal_distance(views[-1], goals).mean())

    scripted = scripted_views(env, s_fresh, goals)
    # the same policies scored by the metric on these goals (π_μ's outcomes, not eval_tasks'
    # uniform goal positions): π_θ is trained on goals like these only
    theta_det = gpim.rollout_theta(state.theta.params, goals, k_theta, deterministic=True, s0=s_fresh)
    on_mu_goals = {"pi_theta_deterministic": dist(theta_det.next_view), "pi_theta_sampled": dist(theta.next_view),
                   "scripted_pusher": dist(scripted), "do_nothing": dist(idle)}
    return {"pi_mu_own_rollouts": rew(mu.next_view), "pi_theta": rew(theta.next_view),
            "scripted_pusher": rew(scripted), "do_nothing": rew(idle),
            "distance_on_mu_goals": on_mu_goals,
            "num_goals": n, "note": "pi_theta, scripted pusher and do-nothing start from fresh layouts "
                                    "that hold the goal's block (env.reset_for_goal, as in training)"}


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


def plot(history, gpim_final, rnd, nothing, out: Path, title: str, scripted=None) -> None:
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
    if scripted is not None:
        ax.axhline(scripted, color="tab:green", ls="-.", label=f"scripted pusher, knows the task ({scripted:.3f})")
    acc = ax.twinx()
    acc.plot([r["env_steps"] for r in history], [r["disc_accuracy"] for r in history], color="tab:purple",
             alpha=0.35, lw=1)
    acc.set_ylim(0, 1)
    acc.set_ylabel("q_φ accuracy on π_μ's data (purple)", fontsize=8)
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
    ap.add_argument("--skip-train", action="store_true",
                    help="analyse the finished run in --runs/--tag again (no training)")
    args = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    command = "nice -n 5 .venv/bin/python -m experiments.push " + " ".join(
        shlex.quote(a) for a in argv if a != "--skip-train").strip()

    try:
        overrides = json_object(args.overrides, "--overrides")
        cfg = with_overrides(preset("push"), overrides)
    except ConfigError as e:
        ap.error(str(e))
    run_dir = Path(args.runs) / args.tag
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    if args.skip_train:
        summary = json.loads((run_dir / "summary.json").read_text())
        earlier = out / ("results.json" if args.tag == "default" else f"{args.tag}_results.json")
        wall = json.loads(earlier.read_text()).get("train_call_wall_s") if earlier.exists() else None
    else:
        if run_dir.exists():
            shutil.rmtree(run_dir)
        summary = train(cfg, run_dir)
        wall = round(time.time() - t0, 1)

    gpim, state = load_run(run_dir)
    env = gpim.env
    s0, goal_views = eval_goal_tasks(gpim)  # the same 50 tasks as the training curve
    key = jax.random.PRNGKey(12345)
    r = make_evaluate(gpim)(state, goal_views, key, s0)
    gp = per_task(env, r["achieved"][:, -1], goal_views, jax.vmap(env.goal_view)(s0))
    rnd = baseline(env, s0, goal_views, "random", key)
    nothing = baseline(env, s0, goal_views, "nothing", key)
    scripted = per_task(env, jax.jit(lambda s, g: scripted_views(env, s, g))(s0, goal_views)[-1], goal_views,
                        jax.vmap(env.goal_view)(s0))
    rewards = reward_check(gpim, state)

    history = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines() if line.strip()]
    suffix = "" if args.tag == "default" else f"{args.tag}_"
    plot(history, gp["mean_normalized_distance"], rnd["mean_normalized_distance"],
         nothing["mean_normalized_distance"], out / f"{suffix}curve.png", f"GPIM push ({args.tag})",
         scripted["mean_normalized_distance"])
    shutil.copy(run_dir / "history.jsonl", out / f"{suffix}history.jsonl")

    results = {
        "command": command,
        "env": "push",
        "num_eval_tasks": int(goal_views.shape[0]),
        "metric": "mean over eval tasks of |target block - goal position| / 10 after T=20 steps",
        "gpim": gp,
        "random": rnd,
        "do_nothing": nothing,
        "scripted_pusher": scripted,
        "q_reward_check": rewards,
        "env_steps": summary["env_steps"],
        "train_wall_s": summary["wall_s"],
        "train_call_wall_s": wall,
        "analysis_wall_s": round(time.time() - t0 - (wall or 0.0), 1),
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
                      for k, v in results.items() if k in ("gpim", "random", "do_nothing", "scripted_pusher",
                                                           "q_reward_check", "env_steps", "train_wall_s")}))
    return results


if __name__ == "__main__":
    main()
