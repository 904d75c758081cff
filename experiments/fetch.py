"""Fetch follows the two user-specified curves (issue 4, item 3; the paper's Fig. 5 f).

    python -m gpim_jax train --env fetch --run-dir RUN          # the CPU preset (12–14 min here, two side by side)
    python -m experiments.fetch --run-dir RUN [--out DIR]

For each curve of :mod:`experiments.fetch_curves` (spiral and helix, ``[1, 100, 3]`` gripper
positions, fitted into two boxes around the start: ``workspace``, ±0.3/0.3/0.25 m, and
``skill``, ±0.6/0.6/0.5 m, about the region π_μ's skills cover; ``fetch_curves`` says why) π_θ
of the trained run is conditioned on the rendered goals g_0..g_99 and rolled deterministically
from the env's initial state. Reported per curve (with the median step of the goal curve):
metric II (the trajectory average of ‖s̃_{t+1} − g_t‖ / distance_scale) and the final-step
distance, beside the same for uniform random actions and for a policy that does not move (the
gripper stays at its start). Every rollout starts from Fetch's constant s_0 (also for runs trained
with ``reset_noise``). Beside them, references that explain the misses:
- ``tracker_metric_II``: a hand-made proportional tracker told the true position (how closely the
  arm can follow the curve at all);
- ``nearest_skill_metric_II``: the closest of π_μ's 50 goal trajectories (what replaying one
  trained skill would score);
- ``reward_contrast``: whether q_φ's reward tells a point of the curve from the start, and how
  much the posterior reward loses 5, 10, 20 cm off the curve;
- ``theta_goal_sensitivity``: π_θ's first action for the goal "stay at p_0", and the 3×3 gain of
  its mocap move per metre of goal move (the tracker's: the identity).
Writes ``fetch_curves.json`` (both scales, and how far π_μ's own
skills reach from the start), ``fetch_curves.png`` (workspace scale) and ``fetch_curves_skill.png``
(goal and achieved x, y, z against t, and the x-y path) into ``--out`` (default: the run
directory).
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from experiments.fetch_curves import SCALES, goal_curves
from experiments.mujoco import goal_skills, pi_mu_views, random_policy_distance
from gpim_jax.evaluate import make_evaluate
from gpim_jax.rollout import rollout
from gpim_jax.train import load_run


def starts(env, n: int):
    """n copies of Fetch's constant s_0 (``default_state``, the grip at p_0): the start of every
    rollout here, since the curves are defined from p_0 (also under ``reset_noise``)."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), env.default_state())


def still_distance(env, goals: np.ndarray) -> np.ndarray:
    """Metric II per goal of a gripper that stays at its initial position p_0."""
    start = jnp.broadcast_to(jnp.asarray(env.initial_grip, jnp.float32), (goals.shape[0], 1, 3))
    return np.asarray(env.goal_distance(start, jnp.asarray(goals)).mean(-1))


def tracker_distance(env, goals: np.ndarray, key) -> tuple[np.ndarray, np.ndarray]:
    """Metric II per goal, and the achieved ``[n, T, 3]``, of a hand-made proportional tracker that
    reads the gripper's true position: a_t = clip((g_t − p_t) / ACTION_SCALE, −1, 1), i.e. the mocap
    target moves by the whole remaining offset to the goal of step t, as far as one action can.
    Not a learnt policy (it is told the goal's position and the action's meaning): a reference for
    how closely the arm can follow each curve in T steps."""
    d, achieved = _tracker(env)(key, jnp.asarray(goals, jnp.float32))
    return np.asarray(d), np.asarray(achieved)


@functools.cache
def _tracker(env):
    """One jitted tracker rollout per env: the goals are an argument, so every curve of one shape
    shares one compile."""
    from envs.fetch import ACTION_SCALE  # here: importing envs.fetch loads MuJoCo

    def run(key, g):  # g: [n, T, 3]
        s0 = starts(env, g.shape[0])

        def policy(obs, t, k):
            pos = obs[:, :3]  # Fetch's observation starts with the grip site's (x, y, z)
            return jnp.clip((g[:, t] - pos) / ACTION_SCALE, -1.0, 1.0)

        _, traj = rollout(env, s0, policy, key, g.shape[1])
        achieved = jnp.swapaxes(traj.next_view, 0, 1)
        return env.goal_distance(achieved, g).mean(-1), achieved

    return jax.jit(run)


def _goal_gain(gpim, params, obs, delta: float):
    """π_θ's deterministic action at observations ``obs`` ``[n, o]`` for the goal "stay where you
    are" (the grip position obs[:, :3]) and for that goal moved ±``delta`` m along each axis:
    returns ``(hold [n, 3], gain [n, 3, 3])`` with gain_ij = ∂(ACTION_SCALE·a_i)/∂g_j by central
    differences, how far the mocap target moves per metre the goal moves (the tracker's: the
    identity while unclipped)."""
    from envs.fetch import ACTION_SCALE  # here: importing envs.fetch loads MuJoCo

    pos = obs[:, :3]  # Fetch's observation starts with the grip site's (x, y, z)
    moves = jnp.concatenate([jnp.zeros((1, 3)), delta * jnp.eye(3), -delta * jnp.eye(3)])  # [7, 3]
    a = jax.vmap(lambda m: gpim.theta_act(params, pos + m, obs, jax.random.PRNGKey(0), True))(moves)  # [7, n, 3]
    gain = jnp.swapaxes(a[1:4] - a[4:7], 0, 1).swapaxes(1, 2) * ACTION_SCALE / (2 * delta)  # [n, i, j]
    return a[0], gain


def goal_sensitivity(gpim, state, delta: float = 0.05) -> dict:
    """How π_θ's deterministic first action reads its goal, at s_0 (:func:`_goal_gain`):
    ``hold_action`` for the goal "stay at p_0" (the tracker's is 0) and the 3×3 ``gain``."""
    hold, gain = jax.jit(lambda o: _goal_gain(gpim, state.theta.params, o, delta))(starts(gpim.env, 1).obs)
    return {"hold_action": np.asarray(hold[0]).round(3).tolist(), "gain": np.asarray(gain[0]).round(3).tolist()}


SENSITIVITY_STEPS = (0, 10, 25, 50, 75)  # goal_sensitivity_along's steps t


def goal_sensitivity_along(gpim, state, goal_views: np.ndarray, delta: float = 0.05) -> dict:
    """π_θ's gain diagonal (x, y, z) along its own rollouts: π_θ follows ``goal_views`` (``[n, T,
    3]``, e.g. π_μ's 50 goal trajectories) deterministically from s_0, and at each t of
    :data:`SENSITIVITY_STEPS` :func:`_goal_gain` is taken at its observation s̃_t. Returns, per t,
    the mean over the n rollouts of the gain diagonal: whether π_θ reads its goal later in the
    episode too, and not only at the start (t = 0 gives :func:`goal_sensitivity`'s diagonal)."""
    params, g = state.theta.params, jnp.asarray(goal_views, jnp.float32)

    def run(key):
        traj = gpim.rollout_theta(params, jnp.swapaxes(g, 0, 1), key, deterministic=True,
                                  s0=starts(gpim.env, g.shape[0]))
        obs = traj.obs[jnp.asarray(SENSITIVITY_STEPS)]  # [S, n, o]
        gain = jax.vmap(lambda o: _goal_gain(gpim, params, o, delta)[1])(obs)  # [S, n, 3, 3]
        return jnp.diagonal(gain, axis1=-2, axis2=-1).mean(1)  # [S, 3]

    gains = np.asarray(jax.jit(run)(jax.random.PRNGKey(0)))
    return {str(t): gains[i].round(3).tolist() for i, t in enumerate(SENSITIVITY_STEPS)}


DROP_RADII = (0.05, 0.1, 0.2)  # m: reward_contrast's offsets from the goal


def reward_contrast(gpim, state, goals: np.ndarray) -> dict:
    """How well π_θ's reward can tell following ``goals`` (``[n, T, 3]``) from standing still, by
    q_φ of the trained run (with its step index where ``disc.time_input``): over the n·T goal
    points g_t,
    - ``q_tells_from_start``: the fraction where argmax_ω q_φ(ω|g_t) differs from q_φ's skill for
      the start p_0 (where it does not, the GPIM reward read at g_t's skill pays a still gripper as
      much as an exact follower, up to q_φ's confidence);
    - ``posterior_gain``: the mean of Σ_ω q_φ(ω|g_t)·[log q_φ(ω|g_t) − log q_φ(ω|p_0)], the
      posterior reward (``theta_reward="posterior"``) of being at g_t less that of being at p_0;
    - ``distinct_skills``: how many skills q_φ's argmax visits along the goals (mean over n);
    - ``posterior_drop_at_m``: for r in :data:`DROP_RADII` m, the mean over the goal points and 16
      directions of Σ_ω q_φ(ω|g_t)·[log q_φ(ω|g_t) − log q_φ(ω|g_t + r·u)]: how much the posterior
      reward loses r metres off the goal (the reward's resolution around the goals)."""
    g = jnp.asarray(goals, jnp.float32)
    start = jnp.broadcast_to(jnp.asarray(gpim.env.initial_grip, jnp.float32), g.shape)
    params = state.disc.params

    def logq(views):  # [n, T, 3] -> [n, T, K], each view at its step t+1
        return jax.vmap(lambda v: gpim.disc.log_probs(params, gpim.disc_view(v)))(views)

    lq_goal, lq_start = logq(g), logq(start)
    skill_goal, skill_start = np.asarray(lq_goal.argmax(-1)), np.asarray(lq_start.argmax(-1))
    gain = jnp.sum(jnp.exp(lq_goal) * (lq_goal - lq_start), -1)
    u = jax.random.normal(jax.random.PRNGKey(0), (16, 3))
    u = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    drop = {}
    for r in DROP_RADII:
        lq_off = jax.vmap(lambda d: logq(g + r * d))(u)  # [16, n, T, K]
        drop[str(r)] = round(float(jnp.sum(jnp.exp(lq_goal) * (lq_goal - lq_off), -1).mean()), 3)
    return {"q_tells_from_start": round(float((skill_goal != skill_start).mean()), 3),
            "posterior_gain": round(float(gain.mean()), 3),
            "distinct_skills": round(float(np.mean([len(set(row)) for row in skill_goal.tolist()])), 1),
            "posterior_drop_at_m": drop}


def median_steps(views: np.ndarray) -> np.ndarray:
    """``[n, T, 3]`` trajectories -> ``[n]``: each one's median step length ‖v_{t+1} − v_t‖."""
    return np.median(np.linalg.norm(np.diff(np.asarray(views), axis=1), axis=-1), axis=1)


def plot(path: Path, curves: dict, achieved: dict, tracked: dict | None = None) -> None:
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
            if tracked is not None:
                ax.plot(t, tracked[name][0][:, j], color="0.6", lw=1, label="tracker (true position)")
            ax.set_title(f"{name}: {lab}")
            ax.set_xlabel("t")
            ax.grid(alpha=0.3)
        ax = axes[row, 3]
        ax.plot(g[:, 0], g[:, 1], "k--", label="goal")
        ax.plot(a[:, 0], a[:, 1], "C3", label="π_θ")
        if tracked is not None:
            ax.plot(tracked[name][0][:, 0], tracked[name][0][:, 1], color="0.6", lw=1)
        ax.set_title(f"{name}: x-y path")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        axes[row, 0].legend()
    fig.tight_layout()
    save_palette_png(fig, path)


def save_palette_png(fig, path: Path, colours: int = 64) -> None:
    """Save a matplotlib figure as a ``colours``-colour palette PNG (~4× smaller than full colour:
    result figures live in the repo, which travels to the GPU machine under a size limit)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    buf.seek(0)
    Image.open(buf).convert("RGB").quantize(colours).save(path, optimize=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sensitivity-only", action="store_true",
                    help="print π_θ's goal sensitivity (at s_0 for goal moves of 0.05 and 0.2 m, and along its "
                         "rollouts on π_μ's goals), write nothing")
    args = ap.parse_args(argv)
    gpim, state = load_run(args.run_dir)
    env = gpim.env
    if env.name != "fetch" or not gpim.trajectory_goals:
        raise SystemExit(f"{args.run_dir} is a {env.name!r} run with {gpim.config.goal_mode} goals; need fetch, trajectory")
    if args.sensitivity_only:
        skill, key = goal_skills(gpim)
        along = goal_sensitivity_along(gpim, state, pi_mu_views(gpim, state, skill, key))
        print(json.dumps({**{str(d): goal_sensitivity(gpim, state, d) for d in (0.05, 0.2)},
                          "gain_diagonal_along_pi_mu_goals_by_t": along}))
        return
    out = Path(args.out or args.run_dir)
    out.mkdir(parents=True, exist_ok=True)
    evaluate = make_evaluate(gpim)
    skill, key = goal_skills(gpim)
    mu_views = pi_mu_views(gpim, state, skill, key)  # [50, T, 3]
    p0 = np.asarray(env.initial_grip)
    offsets = np.abs(mu_views - p0).max(1)  # [50, 3]
    result = {"run_dir": str(args.run_dir), "env_steps": int(state.env_steps),
              # how far π_μ's skills go: the median over 50 goal trajectories of the largest |offset| from p_0
              "pi_mu_reach_median_m": np.median(offsets, 0).round(4).tolist(),
              # and how fast: the median length of one step of those goal trajectories
              "pi_mu_median_step_m": round(float(np.median(median_steps(mu_views))), 4),
              # how alike π_μ's first moves are: the spread (std over the 50 goals) of the offset
              # from p_0 at steps 1 and 5, and the share of goals that have moved +x by step 5
              # (π_μ starts from env.reset: under reset_noise these include the random start)
              "pi_mu_offset_std_t1_m": (mu_views[:, 0] - p0).std(0).round(4).tolist(),
              "pi_mu_offset_std_t5_m": (mu_views[:, 4] - p0).std(0).round(4).tolist(),
              "pi_mu_plus_x_at_t5": round(float((mu_views[:, 4, 0] > p0[0]).mean()), 3),
              # the same contrast on the 50 goal trajectories π_θ trains on
              "pi_mu_reward_contrast": reward_contrast(gpim, state, mu_views),
              # π_θ's first action: does it move toward where the goal says (goal_sensitivity)
              "theta_goal_sensitivity": goal_sensitivity(gpim, state)}
    print("π_μ's reach from p_0 (median of 50 goal trajectories' largest |offset|, m):",
          result["pi_mu_reach_median_m"], "; median step (m):", result["pi_mu_median_step_m"])
    for scale, key_name, png in (("workspace", "curves", "fetch_curves.png"), ("skill", "curves_skill_scale", "fetch_curves_skill.png")):
        reach, _ = SCALES[scale]
        curves = {name: g for name, (g, _) in goal_curves(env.initial_grip, scale).items()}
        result[key_name] = {}
        achieved, tracked = {}, {}
        for name, g in curves.items():
            env.validate_goal_views(g, trajectory=True)
            r = evaluate(state, jnp.asarray(g), jax.random.PRNGKey(args.seed), s0=starts(env, g.shape[0]))
            achieved[name] = np.asarray(r["achieved"])
            tracker_d, tracked[name] = tracker_distance(env, g, jax.random.PRNGKey(args.seed))
            result[key_name][name] = {
                "reach_m": reach.tolist(),
                "goal_median_step_m": round(float(median_steps(g)[0]), 4),
                "gpim_metric_II": float(np.asarray(r["trajectory"]).mean()),
                "gpim_final": float(np.asarray(r["final"]).mean()),
                "random_metric_II": float(random_policy_distance(gpim, g, s0=starts(env, g.shape[0])).mean()),
                "still_metric_II": float(still_distance(env, g).mean()),
                # the hand-made tracker (reads the true position): how closely the arm can follow
                "tracker_metric_II": float(tracker_d.mean()),
                # the closest of π_μ's 50 goal trajectories to the curve: what replaying the
                # best-matching trained skill would score, without composing anything new
                "nearest_skill_metric_II": float(np.asarray(env.goal_distance(
                    jnp.asarray(mu_views), jnp.asarray(g))).mean(-1).min()),
                # can q_φ tell being on the curve from standing still (reward_contrast)
                "reward_contrast": reward_contrast(gpim, state, g),
            }
            print(scale, name, json.dumps(result[key_name][name]), flush=True)
        result["mean_gpim_metric_II" + ("" if scale == "workspace" else "_skill_scale")] = float(
            np.mean([c["gpim_metric_II"] for c in result[key_name].values()]))
        plot(out / png, curves, achieved, tracked)
    (out / "fetch_curves.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
