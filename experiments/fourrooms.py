"""Four-room gridworld (paper, Appendix A.4, Figs. 14 and 15): room-code goals, and a held-out room.

    nice -n 5 .venv/bin/python -m experiments.fourrooms --out runs/fourrooms --seeds 0,1,2

For each seed, trains two GPIM runs of the ``fourrooms`` env preset with
:func:`gpim_jax.train.train`:

* ``all``: π_θ trains on the codes of every room π_μ reaches (Fig. 14);
* ``holdout``: the same with ``holdout_goals="magenta"``: π_θ never trains on a goal in the
  magenta room, i.e. never sees the code 11 (Fig. 15).

Then evaluates π_θ of each run deterministically (argmax action) on ``--episodes`` goals per
room, each a uniform cell of the room rendered to its 2-bit code, from the hub centre (the env's
``eval_tasks``): success = the final cell lies in the goal's room. The env and its start are
deterministic and all goals of a room render to the same code, so a run's deterministic
episodes for one room are all alike (0 or 1): hence several seeds, and also the success of the
stochastic policy (sampled actions) on the same tasks, where each seed grades. Also reported:
where the episodes end (room confusion counts), which room each skill of π_μ reaches, and the
mean of the run's own evaluations over the second half of training (how steady the final figure
is). Writes ``results.json`` and ``fourrooms.png`` under ``--out`` and copies them, with each
run's ``history.jsonl`` / ``summary.json`` / ``config.json``, to ``--results``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs.gridworld import ACTION_NAMES, ROOM_CODES, ROOM_COLOURS, ROOMS
from gpim_jax.config import ConfigError, json_object, preset, with_overrides

RUNS = ("all", "holdout")
EVAL_SEED = 12345


def run_configs(overrides: dict, seed: int):
    base = with_overrides(preset("fourrooms"), {**overrides, "seed": seed})
    return {"all": base, "holdout": with_overrides(base, {"holdout_goals": "magenta"})}


def evaluate_run(run_dir: Path, episodes: int) -> dict:
    """Per-room success of π_θ (deterministic and stochastic) and π_μ's skill -> room map."""
    from gpim_jax.evaluate import make_evaluate
    from gpim_jax.train import load_run

    gpim, state = load_run(run_dir)
    env = gpim.env
    key = jax.random.PRNGKey(EVAL_SEED)
    n = episodes * len(ROOMS)
    s0, goals = jax.jit(lambda k: env.eval_tasks(k, n))(key)  # goal i in room ROOMS[i % 4]
    goal_room = np.asarray(env.room_of(goals))
    evaluate = make_evaluate(gpim)
    out = evaluate(state, goals, jax.random.fold_in(key, 1), s0)
    end_room = np.asarray(env.room_of(out["achieved"][:, -1]))
    success = np.asarray(out["success"])

    # the stochastic policy (sampled actions), same tasks
    stoch = jax.jit(
        lambda st, g, k, s: gpim.rollout_theta(st.theta.params, g, k, deterministic=False, s0=s)
    )(state, goals, jax.random.fold_in(key, 2), s0)
    stoch_success = np.asarray(env.success(stoch.next_view[-1], goals))

    res: dict = {"success": {}, "stochastic_success": {}, "ends_in": {}}
    for i, room in enumerate(ROOMS):
        m = goal_room == i
        res["success"][room] = float(success[m].mean())
        res["stochastic_success"][room] = float(stoch_success[m].mean())
        ends = end_room[m]
        res["ends_in"][room] = {r: int((ends == j).sum()) for j, r in enumerate(ROOMS)}
        res["ends_in"][room]["hub"] = int((ends < 0).sum())
    res["episodes_per_room"] = episodes
    # the greedy π_θ's path for the first goal of each room, and its action logits where that path
    # ends (what it keeps doing there), to see how a held-out code's episodes fail
    cells = np.asarray(out["achieved"])
    res["argmax_path"], res["argmax_end_logits"] = {}, {}
    for i, room in enumerate(ROOMS):
        j = int(np.flatnonzero(goal_room == i)[0])
        res["argmax_path"][room] = cells[j].astype(int).tolist()
        end_obs = env._obs(jnp.asarray(cells[j, -1], jnp.float32))[None]
        sac = gpim.theta_sac
        feat = sac.join(end_obs, sac.encode_goal(state.theta.params["encoder"], gpim.render(goals[j][None])))
        logits = np.asarray(sac.actor.apply(state.theta.params["actor"], feat))[0]
        res["argmax_end_logits"][room] = dict(zip(ACTION_NAMES, np.round(logits, 2).tolist()))
    res["mean_success"] = float(success.mean())

    # π_μ: where each skill ends (stochastic rollouts from the env's initial states)
    K = gpim.config.num_skills
    reps = 100
    skills = jnp.repeat(jnp.arange(K), reps)
    mu = jax.jit(lambda st, sk, k: gpim.rollout_mu(st.mu.params, sk, k))(state, skills, jax.random.fold_in(key, 3))
    mu_room = np.asarray(env.room_of(mu.next_view[-1])).reshape(K, reps)
    res["skills"] = {
        str(k): {**{r: float((mu_room[k] == j).mean()) for j, r in enumerate(ROOMS)}, "hub": float((mu_room[k] < 0).mean())}
        for k in range(K)
    }
    summary = json.loads((run_dir / "summary.json").read_text())
    res["env_steps"] = summary["env_steps"]
    res["train_wall_s"] = summary["wall_s"]
    # how steady the figures were: mean of the run's evaluations (40 goals, deterministic) over the
    # second half of training, from history.jsonl
    rows = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines() if line.strip()]
    half = [r for r in rows if "eval_success" in r and r["env_steps"] > res["env_steps"] / 2]
    res["second_half_evals"] = {
        "n": len(half),
        "eval_success_mean": _mean([r["eval_success"] for r in half]),
        **({"heldout_success_mean": _mean([r["heldout_success"] for r in half])}
           if half and "heldout_success" in half[0] else {}),
    }
    return res


def _mean(xs):
    return float(np.mean(xs)) if xs else float("nan")


def aggregate(per_seed: dict) -> dict:
    """Mean over seeds of the per-room figures of one run."""
    seeds = list(per_seed.values())
    out = {
        key: {r: _mean([s[key][r] for s in seeds]) for r in ROOMS}
        for key in ("success", "stochastic_success")
    }
    out["seeds_with_success_ge_0.9"] = {r: int(sum(s["success"][r] >= 0.9 for s in seeds)) for r in ROOMS}
    out["seeds_with_success_ge_0.5"] = {r: int(sum(s["success"][r] >= 0.5 for s in seeds)) for r in ROOMS}
    out["num_seeds"] = len(seeds)
    out["env_steps"] = seeds[0]["env_steps"] if seeds else 0
    out["train_wall_s_mean"] = _mean([s["train_wall_s"] for s in seeds])
    return out


def plot(results: dict, out_dir: Path, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    ax = axes[0]
    styles = {"all": "-", "holdout": "--"}
    labelled = set()
    for name in RUNS:
        for seed in results["seeds"]:
            hist = out_dir / f"seed{seed}" / name / "history.jsonl"
            if not hist.exists():
                continue
            rows = [json.loads(line) for line in hist.read_text().splitlines() if line.strip()]
            ev = [r for r in rows if "eval_success" in r]
            x = [r["env_steps"] for r in ev]
            lab = f"{name}: success, goals in all 4 rooms"
            ax.plot(x, [r["eval_success"] for r in ev], styles[name], color="k", lw=1, alpha=0.7,
                    label=None if lab in labelled else lab)
            labelled.add(lab)
            if ev and "heldout_success" in ev[0]:
                lab = f"{name}: success, magenta goals (11, never trained)"
                ax.plot(x, [r["heldout_success"] for r in ev], styles[name], color=ROOM_COLOURS["magenta"],
                        lw=1, alpha=0.8, label=None if lab in labelled else lab)
                labelled.add(lab)
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("fraction of episodes ending in the goal's room")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"during training (deterministic π_θ), one line per seed ({len(results['seeds'])} seeds)", fontsize=9)

    ax = axes[1]
    width = 0.38
    for j, name in enumerate(RUNS):
        if name not in results["summary"]:
            continue
        agg = results["summary"][name]
        xs = np.arange(len(ROOMS)) + (j - 0.5) * width
        ax.bar(xs, [agg["success"][r] for r in ROOMS], width, color=[ROOM_COLOURS[r] for r in ROOMS],
               edgecolor="k", hatch="//" if name == "holdout" else None,
               label=f"{name}: deterministic π_θ, mean over seeds")
        ax.plot(xs, [agg["stochastic_success"][r] for r in ROOMS], "kx", ms=7,
                label="sampled actions" if j == 0 else None)
        for seed, res in results["runs"][name].items():
            ax.plot(xs, [res["success"][r] for r in ROOMS], "k.", ms=4, alpha=0.6,
                    label="one seed (deterministic)" if j == 0 and seed == str(results["seeds"][0]) else None)
        for x, r in zip(xs, ROOMS):
            ax.text(x, agg["success"][r] + 0.02, f"{agg['success'][r]:.2f}", ha="center", va="bottom", fontsize=8)
    ax.axhline(0.9, color="grey", lw=0.8, ls=":")
    ax.axhline(0.5, color=ROOM_COLOURS["magenta"], lw=0.8, ls=":")
    ax.set_xticks(np.arange(len(ROOMS)))
    ax.set_xticklabels([f"{r} goal\n{''.join(str(int(b)) for b in ROOM_CODES[r])}" for r in ROOMS])
    ax.set_ylim(0, 1.15)
    ax.set_ylabel("success (final cell in the goal's room)")
    e = results["episodes_per_room"]
    ax.set_title(f"final π_θ from the hub centre, {e} episodes per room and seed\n"
                 "plain: all rooms trained; hatched: trained without magenta", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="runs/fourrooms", help="run directories go here")
    ap.add_argument("--results", default="experiments/results/fourrooms", help="small result files are copied here")
    ap.add_argument("--overrides", default="{}", help="GPIMConfig overrides of the env preset (JSON)")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds; each trains both runs")
    ap.add_argument("--episodes", type=int, default=50, help="evaluation episodes per room")
    ap.add_argument("--runs", default="all,holdout", help="which runs to train and evaluate")
    ap.add_argument("--eval-only", action="store_true", help="evaluate existing run directories")
    args = ap.parse_args(argv)

    from gpim_jax.train import train

    try:  # every config is checked before the first run trains
        overrides = json_object(args.overrides, "--overrides")
        seeds = [int(s) for s in args.seeds.split(",") if s]
        names = [n for n in args.runs.split(",") if n]
        unknown = sorted(set(names) - {"all", "holdout"})
        if unknown:
            raise ConfigError(f"unknown --runs {unknown}; choose from ['all', 'holdout']")
        for seed in seeds:
            run_configs(overrides, seed)
    except ValueError as e:  # ConfigError, or a --seeds item that is not an integer
        ap.error(str(e))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {
        "command": " ".join(["python -m experiments.fourrooms"] + (sys.argv[1:] if argv is None else list(argv))),
        "env": "fourrooms",
        "overrides": overrides,
        "seeds": seeds,
        "episodes_per_room": args.episodes,
        "device": str(jax.devices()[0]),
        "runs": {n: {} for n in names},
    }
    t_all = time.time()
    for seed in seeds:
        configs = run_configs(overrides, seed)
        for name in names:
            run_dir = out / f"seed{seed}" / name
            if not args.eval_only:
                t0 = time.time()
                train(configs[name], run_dir, log=lambda s, n=name: print(f"seed {seed} {n}: {s}", flush=True))
                total = round(time.time() - t0, 1)
            res = evaluate_run(run_dir, args.episodes)
            if not args.eval_only:
                res["total_wall_s"] = total  # train() including compilation, evaluations, checkpoints
            results["runs"][name][str(seed)] = res
            print(f"seed {seed} {name}: success per room {res['success']} "
                  f"(sampled actions {res['stochastic_success']})", flush=True)
    results["config"] = {n: json.loads(run_configs(overrides, seeds[0])[n].to_json()) for n in names}
    results["summary"] = {n: aggregate(results["runs"][n]) for n in names}
    results["wall_s_total"] = round(time.time() - t_all, 1)

    targets = {}
    if "all" in results["summary"]:
        s = results["summary"]["all"]["success"]
        targets["all: every room >= 0.9 (mean over seeds)"] = bool(min(s.values()) >= 0.9)
    if "holdout" in results["summary"]:
        h = results["summary"]["holdout"]
        targets["holdout: magenta >= 0.5 (mean over seeds)"] = bool(h["success"]["magenta"] >= 0.5)
        targets["holdout: magenta >= 0.5 with sampled actions (mean over seeds)"] = bool(
            h["stochastic_success"]["magenta"] >= 0.5)
    results["targets_met"] = targets
    (out / "results.json").write_text(json.dumps(results, indent=2))
    plot(results, out, out / "fourrooms.png")
    print(json.dumps({n: results["summary"][n]["success"] for n in names}), json.dumps(targets), flush=True)

    dest = Path(args.results)
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(out / "results.json", dest / "results.json")
    shutil.copy(out / "fourrooms.png", dest / "fourrooms.png")
    for seed in seeds:
        for name in names:
            src = out / f"seed{seed}" / name
            for f in ("history.jsonl", "summary.json", "config.json"):
                if (src / f).exists():
                    (dest / f"seed{seed}" / name).mkdir(parents=True, exist_ok=True)
                    shutil.copy(src / f, dest / f"seed{seed}" / name / f)


if __name__ == "__main__":
    main()
