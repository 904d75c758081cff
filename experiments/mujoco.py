"""MuJoCo trajectory imitation (the paper's Fig. 5 d–f and metric II): halfcheetah, swimmer, fetch.

Trains GPIM with the env's preset (the CPU preset here, the GPU preset where JAX sees a GPU),
then scores metric II — the trajectory-average normalised distance (1/T) Σ_t ‖s̃_{t+1} − g_t‖ /
scale — on 50 goal trajectories that π_μ (deterministic, random skills) renders, for

* GPIM's π_θ (deterministic),
* a random policy (uniform actions),
* ``skill_oracle``: π_μ re-run with each goal's own skill from a fresh s_0 (what bounds a π_θ
  that is rewarded per skill: the spread of one skill's rollouts),
* with ``--l2``: π_θ of a second run, identical but rewarded by the L2 distance of its view to
  the goal's view (``theta_reward="l2"``; it reads the goal's position, the distance metric II
  measures, so it is an oracle of the metric rather than a plain baseline),
* with ``--l2-state``: π_θ of a third run rewarded by the paper's *L2 Distance*,
  −‖s̃' − s'_g‖² / σ on the whole observation (``theta_reward="l2_state"``, σ = ``--l2-sigma``).

Writes to ``--out``: the run directories (``gpim/``, ``l2/``), ``goals.npy`` (the 50 goal
trajectories, [50, T, d]), ``mujoco.json`` (all figures, wall times, env steps/s, device),
``curve.png`` (metric II against env steps for each run) and ``tracking.png`` (goal and achieved
positions over time for three goals: the paper's Fig. 5 d–f), and ``expert.html`` /
``imitation.html`` (brax's viewer of π_μ's first goal rollout and π_θ's imitation of it).

    python -m experiments.mujoco --env halfcheetah --out runs/hc --l2
    python -m experiments.mujoco --env halfcheetah --out runs/hc --eval-only
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gpim_jax.config import ConfigError, json_object, preset, with_overrides
from gpim_jax.evaluate import make_evaluate
from gpim_jax.rollout import rollout
from gpim_jax.train import load_run, train

N_GOALS = 50
GOAL_SEED = 2024


def goal_skills(gpim, n: int = N_GOALS, seed: int = GOAL_SEED):
    """``(skill [n], key)``: the 50 goals' random skills and the key of their π_μ rollouts."""
    k_skill, k_roll = jax.random.split(jax.random.PRNGKey(seed))
    return jax.random.randint(k_skill, (n,), 0, gpim.config.num_skills), k_roll


def pi_mu_views(gpim, state, skill, key) -> np.ndarray:
    """``[n, T, d]``: the views s_1..s_T of π_μ's deterministic rollouts of ``skill`` [n]."""
    traj = jax.jit(lambda p, k: gpim.rollout_mu(p, skill, k, deterministic=True))(state.mu.params, key)
    return np.asarray(jnp.swapaxes(traj.next_view, 0, 1))


def skill_oracle_distance(gpim, state, goals: np.ndarray, skill, key=None) -> np.ndarray:
    """Metric II per goal of π_μ itself, given each goal's own ``skill`` [n], from fresh s_0 ~ p_0.

    GPIM's π_θ is rewarded by q_φ(ω|s̃), which names the skill and not the goal's particular
    trajectory, so this is what a π_θ that recognises the skill and imitates it perfectly would
    score: the spread of a skill's own deterministic rollouts over initial states. ``key``
    (default ``PRNGKey(GOAL_SEED + 3)``) draws those s_0; the goals' own key gives 0."""
    key = jax.random.PRNGKey(GOAL_SEED + 3) if key is None else key
    again = pi_mu_views(gpim, state, skill, key)
    return np.asarray(gpim.env.goal_distance(jnp.asarray(again), jnp.asarray(goals)).mean(-1))


def run_configs(cfg, l2: bool = False, l2_state: bool = False, l2_sigma=None) -> dict:
    """GPIM's config and the requested L2 baselines'. The baselines are plain L2 policies, as
    every earlier baseline figure measured them: no hindsight relabelling (halfcheetah's GPU
    preset has theta_hindsight 0.25 for GPIM's π_θ; in an L2 run those rows would be HER on the
    L2 reward, a different baseline, not measured). Everything else, π_μ and q_φ included, is GPIM's."""
    runs = {"gpim": cfg}
    plain = {"theta_hindsight": 0.0, "theta_hindsight_horizon": 0}
    if l2:
        runs["l2"] = with_overrides(cfg, {"theta_reward": "l2", **plain})
    if l2_state:
        sigma = {} if l2_sigma is None else {"l2_sigma": l2_sigma}
        runs["l2_state"] = with_overrides(cfg, {"theta_reward": "l2_state", **sigma, **plain})
    return runs


def random_policy_distance(gpim, goals: np.ndarray, seed: int = GOAL_SEED + 1, s0=None) -> np.ndarray:
    """Metric II per goal of uniform random actions from fresh s̃_0 (or the given ``s0``, a batch
    of one env state per goal)."""
    env = gpim.env
    n = goals.shape[0]

    def run(key):
        k_reset, k_roll = jax.random.split(key)
        starts = jax.vmap(env.reset)(jax.random.split(k_reset, n)) if s0 is None else s0

        def policy(obs, t, k):
            return jax.random.uniform(k, (n, env.action_size), minval=-1.0, maxval=1.0)

        _, traj = rollout(env, starts, policy, k_roll, gpim.T)
        achieved = jnp.swapaxes(traj.next_view, 0, 1)
        return env.goal_distance(achieved, jnp.asarray(goals)).mean(-1)

    return np.asarray(jax.jit(run)(jax.random.PRNGKey(seed)))


def theta_distance(gpim, state, goals: np.ndarray, seed: int = GOAL_SEED + 2):
    r = make_evaluate(gpim)(state, jnp.asarray(goals), jax.random.PRNGKey(seed))
    return np.asarray(r["trajectory"]), np.asarray(r["achieved"])


def pipeline_states(gpim, state, goals_tm, skill=None, seed: int = 0):
    """One rollout's brax pipeline states (π_μ with ``skill``, else π_θ on ``goals_tm`` [T, d])."""
    env = gpim.env
    key = jax.random.PRNGKey(seed)
    s = jax.jit(env.reset)(key)
    step = jax.jit(env.step)
    if skill is not None:
        mu_pi = gpim.mu_policy(state.mu.params, jnp.asarray([skill]), deterministic=True)
        act = jax.jit(lambda o: mu_pi(o[None], 0, key)[0])
    else:
        sac = gpim.theta_sac

        def _act(o, g):
            feat = sac.encode_goal(state.theta.params["encoder"], gpim.render(g[None]))
            return sac.act_from_features(state.theta.params, jnp.concatenate([o[None], feat], -1), key, True)[0]

        act_j = jax.jit(_act)
    out = [s.pipeline_state]
    for t in range(gpim.T):
        a = act(s.obs) if skill is not None else act_j(s.obs, jnp.asarray(goals_tm[t]))
        s = step(s, a)
        out.append(s.pipeline_state)
    return out


def write_html(env, states, path: Path) -> bool:
    try:
        from brax.io import html

        path.write_text(html.render(env._env.sys.tree_replace({"opt.timestep": env._env.dt}), states))
        return True
    except Exception as e:  # the viewer is a convenience; the figures do not depend on it
        print(f"note: brax html viewer failed ({type(e).__name__}: {e})")
        return False


def plot(out: Path, runs: dict, goals, achieved, env) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, hist in runs.items():
        xs = [h["env_steps"] for h in hist if "eval_distance" in h]
        ys = [h["eval_distance"] for h in hist if "eval_distance" in h]
        ax.plot(xs, ys, marker="o", ms=3, label=name)
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("metric II (Δr on π_μ's goals)")
    ax.set_title(env.name)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "curve.png", dpi=120)
    plt.close(fig)

    d = goals.shape[-1]
    labels = getattr(env, "view_names", None) or [f"view[{i}]" for i in range(d)]
    fig, axes = plt.subplots(d, 3, figsize=(11, 2.6 * d), squeeze=False)
    for j in range(3):
        for i in range(d):
            ax = axes[i, j]
            ax.plot(goals[j, :, i], "k--", label="goal (π_μ)")
            ax.plot(achieved[j, :, i], "C1", label="π_θ")
            ax.set_ylabel(labels[i])
            if i == 0:
                ax.set_title(f"goal {j}")
        axes[-1, j].set_xlabel("t")
    axes[0, 0].legend()
    fig.tight_layout()
    fig.savefig(out / "tracking.png", dpi=120)
    plt.close(fig)


def history(run_dir: Path) -> list:
    p = run_dir / "history.jsonl"
    return [json.loads(line) for line in p.read_text().splitlines()] if p.exists() else []


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="halfcheetah")
    ap.add_argument("--out", required=True)
    ap.add_argument("--overrides", default="{}", help="JSON overrides of the env's preset")
    ap.add_argument("--l2", action="store_true", help="also train the view-L2 baseline (theta_reward l2)")
    ap.add_argument("--l2-state", action="store_true",
                    help="also train the paper's L2 Distance baseline on whole observations (theta_reward l2_state)")
    ap.add_argument("--l2-sigma", type=float, default=None, help="σ of --l2-state (default: the config's l2_sigma)")
    ap.add_argument("--eval-only", action="store_true")
    ap.add_argument("--train", default=None,
                    help="train only these runs (comma-separated, e.g. l2_state), score all: add a baseline "
                         "to an existing --out")
    ap.add_argument("--no-html", action="store_true")
    args = ap.parse_args(argv)
    try:
        overrides = json_object(args.overrides, "--overrides")
        cfg = with_overrides(preset(args.env), overrides)
    except ConfigError as e:
        ap.error(str(e))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = run_configs(cfg, args.l2, args.l2_state, args.l2_sigma)
    result = {"env": args.env, "device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
              "overrides": overrides, "runs": {}}
    to_train = set(runs) if args.train is None else set(args.train.split(","))
    if to_train - set(runs):
        ap.error(f"--train names runs {sorted(to_train - set(runs))} that these flags do not make: {sorted(runs)}")
    for name, c in runs.items():
        t0 = time.time()
        summary = None if args.eval_only or name not in to_train else train(c, out / name)
        result["runs"][name] = {"train_summary": summary, "command_wall_s": round(time.time() - t0, 1)}

    gpim, state = load_run(out / "gpim")
    skill, goal_key = goal_skills(gpim)
    goals = pi_mu_views(gpim, state, skill, goal_key)
    np.save(out / "goals.npy", goals)
    d_theta, achieved = theta_distance(gpim, state, goals)
    d_rand = random_policy_distance(gpim, goals)
    figures = {"gpim": d_theta, "random": d_rand, "skill_oracle": skill_oracle_distance(gpim, state, goals, skill)}
    for name in ("l2", "l2_state"):
        if name in runs:
            g2, s2 = load_run(out / name)
            figures[name] = theta_distance(g2, s2, goals)[0]
    result["metric_II"] = {k: {"mean": float(v.mean()), "std": float(v.std()), "per_goal": v.round(5).tolist()}
                           for k, v in figures.items()}
    result["ratios"] = {f"gpim/{k}": float(d_theta.mean() / figures[k].mean()) for k in figures if k != "gpim"}
    # how far the goals go: mean distance of their final points from their mean start, / scale
    result["goal_spread"] = float(np.linalg.norm(goals[:, -1] - goals[:, :1].mean(0), axis=-1).mean()
                                  / gpim.env.distance_scale)
    plot(out, {k: history(out / k) for k in runs}, goals, achieved, gpim.env)
    if not args.no_html and hasattr(gpim.env, "_env"):
        skill0 = int(jax.random.randint(jax.random.split(jax.random.PRNGKey(GOAL_SEED))[0], (N_GOALS,), 0,
                                        gpim.config.num_skills)[0])
        write_html(gpim.env, pipeline_states(gpim, state, None, skill=skill0), out / "expert.html")
        write_html(gpim.env, pipeline_states(gpim, state, goals[0]), out / "imitation.html")
    (out / "mujoco.json").write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v["mean"] for k, v in result["metric_II"].items()} | result["ratios"], indent=1))


if __name__ == "__main__":
    main()
