"""Archery (paper §5, Fig. 4): train GPIM on the deterministic and the stochastic archery task,
plot the learned reward log q_φ(ω|s) − log p(ω) against the landing position s for three targets,
and measure where π_θ's arrows land.

    .venv/bin/python -m experiments.archery [--out experiments/results/archery] [--seed 0]

For each variant (``Archery()`` and ``Archery(stochastic=True)``, where the angle is mirrored with
probability 0.5) this trains the env's preset with GPIM's own pure step functions
(``init_state`` / ``make_train_call``) in a small host loop, then

* picks three skills ω whose deterministic π_μ landing positions (the *targets*) are spread over
  the line: for each of the reference positions −3.5, 0.5 and 2.5, the skill landing nearest to it
  (in the stochastic env a skill lands at its aim x or at −x, so both count as its landings);
* evaluates the learned reward r(s; ω) = log q_φ(ω|s) − log p(ω) on 401 landing positions
  covering the whole line;
* conditions π_θ (deterministic, tanh of its mean) on each target rendered as its goal, and on 50
  goals uniform on the line, and measures the normalised landing error |x − g| / L.

In the stochastic env a deterministic π_θ still lands at ±x (the env mirrors half the shots), so
there the report gives the *aimed* error (unmirrored shot), the *mirrored* error, their mean (the
exact expected error under the 50 % coin), the smaller of the two (does π_θ aim at ±g?) and the
error of sampled shots (``make_evaluate``), plus the floor no policy can beat there:
min_a E|x − g| / L = |g| / L (reached by any aim with |x| ≤ |g|).

Writes ``<out>/archery_reward.png`` (one panel per variant) and ``<out>/results.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs.archery import Archery
from gpim_jax.config import preset, with_overrides
from gpim_jax.evaluate import make_evaluate, make_evaluate_skills
from gpim_jax.sac import Obs
from gpim_jax.train_step import GPIM, init_state, make_train_call

GRID = 401
ZOOM = 8.0  # nats below log K shown in the figure's lower row
N_UNIFORM = 50
REFERENCES = (-3.5, 0.5, 2.5)  # where the three targets should lie (distinct |x|: see analyse)
COLOURS = ("tab:red", "tab:green", "tab:blue")


def train_variant(stochastic: bool, seed: int, overrides: dict, log=print):
    env = Archery(stochastic=stochastic)
    cfg = with_overrides(preset("archery"), {"seed": seed, **overrides})
    gpim = GPIM(cfg, env)
    per_call = cfg.env_steps_per_train_step(gpim.T) * cfg.steps_per_call
    calls = math.ceil(cfg.total_env_steps / per_call)
    state = init_state(cfg, env)
    call = make_train_call(cfg, env)
    delta_r = make_evaluate_skills(gpim, 256)
    history = []
    t0 = time.time()
    t_first = None
    for i in range(calls):
        state, m = call(state)
        m = jax.device_get(m)
        now = time.time()
        if t_first is None:
            t_first = now - t0  # includes compilation
        row = {"env_steps": int(state.env_steps), "time_s": round(now - t0, 2),
               **{k: round(float(v), 4) for k, v in m.items()}}
        if (i + 1) % 5 == 0 or i + 1 == calls:
            row["delta_r_eval"] = round(float(delta_r(state, jax.random.PRNGKey(seed + 77 + i)).mean()), 4)
            log(f"  [{row['time_s']:6.1f}s] {env.name}: env steps {row['env_steps']:>7d}  "
                f"disc acc {row['disc_accuracy']:.2f}  Δr train {row['delta_r']:.3f}  eval {row['delta_r_eval']:.3f}")
        history.append(row)
    jax.block_until_ready(state)
    wall = time.time() - t0
    return gpim, state, history, {"train_wall_s": round(wall, 1), "first_call_s": round(t_first, 1),
                                  "env_steps": int(state.env_steps), "train_steps": int(state.train_steps)}


def analyse(gpim: GPIM, state, seed: int) -> dict:
    env: Archery = gpim.env
    K = gpim.config.num_skills
    L = env.distance_scale
    obs0 = jnp.zeros((K, env.observation_size))  # every episode starts from the same s_0

    # π_μ's deterministic aim of every skill (its unmirrored landing)
    mu_action = gpim.mu_sac.act(state.mu.params, gpim.skill_obs(obs0, jnp.arange(K)), None, deterministic=True)
    aims = np.asarray(env.landing(mu_action, False))[:, 0]

    # three targets: for each reference position, the skill with a landing nearest to it; in the
    # stochastic env a skill lands at its aim or at the mirror image, so both count as its landings
    chosen, targets = [], []
    for ref in REFERENCES:
        cand = np.concatenate([aims, -aims]) if env.stochastic else aims
        i = int(np.argmin(np.abs(cand - ref)))
        chosen.append(i % K)
        targets.append(float(cand[i]))
    targets = np.asarray(targets)

    # the learned reward over the whole line
    s = jnp.linspace(env.view_low[0], env.view_high[0], GRID)[:, None]
    s_np = np.asarray(s)[:, 0]
    # r(s; ω) for every skill: log q_φ(·|s) − log p(ω), p uniform (= disc.reward, all ω at once)
    all_rewards = np.asarray(gpim.disc.log_probs(state.disc.params, s)) + math.log(K)  # [GRID, K]
    rewards = all_rewards[:, chosen].T  # [3, GRID]

    def r_at(k, pos):
        return float(np.interp(pos, s_np, all_rewards[:, k]))

    # how symmetric is the learned reward: r(aim) vs r(−aim) over the skills aiming off-centre
    off = [k for k in range(K) if abs(aims[k]) > 1.0]
    symmetry = {
        "skills_with_abs_aim_gt_1": len(off),
        "mean_reward_at_aim": round(float(np.mean([r_at(k, aims[k]) for k in off])), 3),
        "mean_reward_at_mirror_of_aim": round(float(np.mean([r_at(k, -aims[k]) for k in off])), 3),
        "mean_abs_r(s)-r(-s)_over_line_and_skills": round(float(np.mean(np.abs(all_rewards - all_rewards[::-1]))), 3),
    }

    def theta_aim(goals):  # π_θ's deterministic action for goals [N] -> its unmirrored landing [N]
        goals = jnp.asarray(goals, jnp.float32)[:, None]
        o = jnp.zeros((goals.shape[0], env.observation_size))
        a = gpim.theta_sac.act(state.theta.params, Obs(state=o, goal=gpim.render(goals)), None, deterministic=True)
        return np.asarray(env.landing(a, False))[:, 0]

    def errors(goals, x):
        out = {"aimed": np.abs(x - goals) / L}
        if env.stochastic:
            out["mirrored"] = np.abs(-x - goals) / L
            out["expected"] = 0.5 * (out["aimed"] + out["mirrored"])  # exact under the 50 % coin
            out["expected_floor"] = np.abs(goals) / L  # min over all aims of the expected error
            out["best_of_two"] = np.minimum(out["aimed"], out["mirrored"])  # does π_θ aim at ±g?
        return out

    def local_maxima(r):
        peak = r.max()
        idx = [i for i in range(len(r)) if r[i] > peak - 1.0
               and (i == 0 or r[i] > r[i - 1]) and (i == len(r) - 1 or r[i] >= r[i + 1])]
        return [round(float(s_np[i]), 3) for i in idx]

    x_t = theta_aim(targets)
    e_t = errors(targets, x_t)
    per_target = []
    for j, k in enumerate(chosen):
        g = float(targets[j])
        row = {
            "reference": REFERENCES[j],
            "skill": k,
            "target": round(g, 4),
            "theta_landing_aimed": round(float(x_t[j]), 4),
            **{f"error_{name}": round(float(v[j]), 4) for name, v in e_t.items()},
            "reward_at_target": round(r_at(k, g), 3),
            "reward_at_mirror_of_target": round(r_at(k, -g), 3),
            "reward_max": round(float(rewards[j].max()), 3),
            "reward_argmax": round(float(s_np[rewards[j].argmax()]), 3),
            "reward_min": round(float(rewards[j].min()), 3),
            "reward_local_maxima_within_1_nat_of_max": local_maxima(rewards[j]),
        }
        if env.stochastic:
            row["theta_landing_mirrored"] = round(float(-x_t[j]), 4)
        per_target.append(row)

    # 50 uniform goals (the env's evaluation tasks)
    s0, goals = env.eval_tasks(jax.random.PRNGKey(seed + 10_000), N_UNIFORM)
    goals_np = np.asarray(goals)[:, 0]
    e_u = errors(goals_np, theta_aim(goals_np))
    sampled = make_evaluate(gpim)(state, goals, jax.random.PRNGKey(seed + 10_001), s0)
    uniform = {"n_goals": N_UNIFORM, **{f"mean_error_{k}": round(float(v.mean()), 4) for k, v in e_u.items()}}
    uniform["mean_error_sampled_shots"] = round(float(np.asarray(sampled["final"]).mean()), 4)
    uniform["success_sampled_shots"] = round(float(np.asarray(sampled["success"]).mean()), 3)
    if not env.stochastic:  # there the aimed landing is the landing: both measurements must agree
        assert abs(uniform["mean_error_aimed"] - uniform["mean_error_sampled_shots"]) < 1e-4, uniform
    return {
        "skill_aims_sorted": [round(float(a), 3) for a in np.sort(aims)],
        "targets": per_target,
        "uniform_goals": uniform,
        "reward_symmetry": symmetry,
        "_plot": {"s": s_np, "rewards": rewards, "targets": targets, "theta": x_t, "chosen": chosen},
    }


def plot(panels, path: Path, log_k: float):
    """Top row: the reward over the whole line; bottom row: the same, zoomed onto its top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(panels)
    fig, axes = plt.subplots(2, n, figsize=(6.2 * n, 7.6), sharey="row", squeeze=False,
                             gridspec_kw={"height_ratios": [1.0, 0.8]})
    lo = min(float(np.min(p["rewards"])) for _, _, p in panels)
    for col, (title, stochastic, p) in enumerate(panels):
        for row, (y0, y1) in enumerate(((lo - 1.0, log_k + 0.8), (log_k - ZOOM, log_k + 0.8))):
            ax = axes[row, col]
            tri = y0 + 0.06 * (y1 - y0)
            for j in range(len(p["chosen"])):
                c = COLOURS[j]
                g = p["targets"][j]
                ax.plot(p["s"], p["rewards"][j], color=c, lw=2, label=f"skill ω={p['chosen'][j]}, target {g:+.2f}")
                ax.axvline(g, color=c, ls="--", lw=1)
                ax.plot([g], [log_k + 0.4], marker="*", ms=14, color=c, mec="k", zorder=5)
                ax.plot([p["theta"][j]], [tri], marker="^", ms=10, color=c, mec="k", zorder=5)
                if stochastic:
                    ax.axvline(-g, color=c, ls=":", lw=1)
                    ax.plot([-g], [log_k + 0.4], marker="*", ms=12, mfc="none", mec=c, zorder=5)
                    ax.plot([-p["theta"][j]], [tri], marker="^", ms=9, mfc="none", mec=c, zorder=5)
            ax.axhline(log_k, color="grey", lw=0.8)
            ax.set_xlim(p["s"][0], p["s"][-1])
            ax.set_ylim(y0, y1)
            if row == 0:
                ax.set_title(title)
                ax.legend(fontsize=8, loc="lower center")
            else:
                ax.set_xlabel("landing position s")
        axes[0, 0].set_ylabel("learned reward  log q_φ(ω|s) − log p(ω)")
        axes[1, 0].set_ylabel(f"the same, top {ZOOM:g} nats")
    fig.text(0.5, 0.005, "★ target (a landing of skill ω under deterministic π_μ; hollow: its mirror image)   "
             "▲ π_θ's landing for that goal (hollow: when the shot is mirrored)   grey line: log K (the maximum)",
             ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="experiments/results/archery")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--total-env-steps", type=int, default=None, help="default: the env preset's")
    ap.add_argument("--variants", default="deterministic,stochastic")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    overrides = {} if args.total_env_steps is None else {"total_env_steps": args.total_env_steps}

    results = {
        "command": " ".join([".venv/bin/python -m experiments.archery", *sys.argv[1:]]),
        "device": f"{jax.devices()[0].platform} ({platform.processor() or platform.machine()}), "
                  f"jax {jax.__version__}",
        "seed": args.seed,
        "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        "variants": {},
    }
    panels = []
    log_k = None
    t_all = time.time()
    cpu_all = time.process_time()
    for variant in args.variants.split(","):
        stochastic = {"deterministic": False, "stochastic": True}[variant]
        print(f"training {variant} archery ...", flush=True)
        gpim, state, history, timing = train_variant(stochastic, args.seed, overrides)
        res = analyse(gpim, state, args.seed)
        p = res.pop("_plot")
        log_k = math.log(gpim.config.num_skills)
        panels.append((f"{variant} archery" + (" (angle mirrored w.p. 0.5)" if stochastic else ""), stochastic, p))
        last = history[-1]
        results["variants"][variant] = {
            "env": f"envs.archery.Archery(stochastic={stochastic})",
            "config": json.loads(gpim.config.to_json()),
            **timing,
            "final_train_metrics": {k: last[k] for k in ("disc_accuracy", "disc_loss", "delta_r", "delta_r_eval",
                                                        "mu/rollout_reward", "theta/rollout_reward", "mu/entropy")},
            **res,
        }
        (out / f"history_{variant}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in history))
        print(json.dumps({k: results["variants"][variant][k] for k in ("targets", "uniform_goals", "reward_symmetry")}))
    results["total_wall_s"] = round(time.time() - t_all, 1)
    results["process_cpu_s"] = round(time.process_time() - cpu_all, 1)  # all threads, not inflated by other users
    results["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    plot(panels, out / "archery_reward.png", log_k)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {out / 'archery_reward.png'} and {out / 'results.json'} ({results['total_wall_s']} s)")


if __name__ == "__main__":
    main()
