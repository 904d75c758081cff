"""The two user-specified 3-D goal curves for ``fetch``, written as trajectory-goal files.

    python -m experiments.fetch_curves --out runs/fetch_curves

writes ``spiral.npy`` and ``helix.npy``, each ``[1, T, 3]`` float32 goal views (T = 100, the
env's path length), for ``python -m gpim_jax evaluate --goals ...``:

* spiral: (x, y, z) = (t·sin t / 50, t·cos t / 50 − 1/50, −log(t + 1) / 5)
* helix:  (x, y, z) = (t / 5, cos t / 5 − 1/5, sin t / 5)

with t = 10·k / T, k = 0..T−1 (t ∈ [0, 10)).

Scaling into the workspace: both curves are given in arbitrary units around c(0) = (0, -1/50, 0)
and (0, 0, 0). Each is mapped by g(t) = p_0 + s·(c(t) − c(0)): it starts at the gripper's start
p_0 = ``Fetch().initial_grip`` (1.342, 0.749, 0.573) and keeps its shape (one isotropic factor,
no rotation). s is the largest factor that keeps the whole curve inside the *comfortable*
workspace, the box p_0 ± :data:`REACH` (0.3 m in x and y, 0.25 m in z: about what uniformly
random actions reach in 100 steps, well inside the env's view box), capped at :data:`MAX_SCALE`.

A second, *skill-scale* pair (:data:`SKILL_REACH`, 0.6 m in x and y, 0.5 m in z) fits the same
curves into a box about as wide as the region π_μ's skills cover in 100 steps: in the K = 64 CPU
runs of sessions 32–33 the median over 50 of π_μ's goal trajectories of the largest offset from
p_0 is 0.34–0.53, 0.61–0.81 and 0.56–0.70 m in x, y and z (``python -m experiments.fetch``
prints it for the run it scores). So the workspace-scale curves are smaller than most goal
trajectories π_θ trains on, and the skill-scale ones about their size. Both are also kept inside where constant actions
take the grip (:data:`REACHABLE_LOW` / :data:`REACHABLE_HIGH`), which caps the helix's length at
the far x end. ``--reach`` picks the box for the files.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from envs.fetch import VIEW_HIGH, VIEW_LOW

T = 100
T_MAX = 10.0
REACH = np.array([0.3, 0.3, 0.25], np.float32)
SKILL_REACH = np.array([0.6, 0.6, 0.5], np.float32)
MAX_SCALE = 1.0
# the skill-scale box may stretch the raw curves (the spiral's raw extent is ~0.2 units)
SKILL_MAX_SCALE = 10.0
SCALES = {"workspace": (REACH, MAX_SCALE), "skill": (SKILL_REACH, SKILL_MAX_SCALE)}
# where constant actions take the grip in 100 steps: Fetch's view box less the 5 cm it adds on
# each side (envs/fetch.py's docstring). The skill-scale curves also stay inside it (the helix
# would pass x = 1.75)
REACHABLE_LOW = np.asarray(VIEW_LOW) + 0.05
REACHABLE_HIGH = np.asarray(VIEW_HIGH) - 0.05


def raw_curves(T: int = T, t_max: float = T_MAX) -> dict:
    t = np.arange(T, dtype=np.float64) * (t_max / T)
    spiral = np.stack([t * np.sin(t) / 50, t * np.cos(t) / 50 - 1 / 50, -np.log(t + 1) / 5], -1)
    helix = np.stack([t / 5, np.cos(t) / 5 - 1 / 5, np.sin(t) / 5], -1)
    return {"spiral": spiral, "helix": helix}


def fit(curve: np.ndarray, start: np.ndarray, reach: np.ndarray = REACH, max_scale: float = MAX_SCALE,
        low=None, high=None):
    """``start + s·(curve − curve[0])`` with the largest s ≤ max_scale inside start ± reach and,
    where given, inside the box [low, high]."""
    rel = curve - curve[0]
    room_up = np.asarray(reach, np.float64) if high is None else np.minimum(reach, np.asarray(high) - start)
    room_down = np.asarray(reach, np.float64) if low is None else np.minimum(reach, start - np.asarray(low))
    room = np.where(rel > 0, room_up, room_down)
    with np.errstate(divide="ignore"):
        lim = np.where(np.abs(rel) > 0, room / np.maximum(np.abs(rel), 1e-12), np.inf)
    s = float(min(max_scale, lim.min()))
    return (start + s * rel).astype(np.float32), s


def goal_curves(start, scale: str = "workspace") -> dict:
    """name -> ([1, T, 3] float32 goal views, scale factor), in the box of ``SCALES[scale]``."""
    if scale not in SCALES:
        raise ValueError(f"unknown curve scale {scale!r}; choose one of {sorted(SCALES)}")
    reach, max_scale = SCALES[scale]
    start = np.asarray(start, np.float64)
    out = {}
    for name, c in raw_curves().items():
        g, s = fit(c, start, reach, max_scale, REACHABLE_LOW, REACHABLE_HIGH)
        out[name] = (g[None], s)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/fetch_curves")
    ap.add_argument("--reach", choices=sorted(SCALES), default="workspace",
                    help="the box the curves are fitted into: workspace (p_0 ± 0.3/0.3/0.25 m) or skill (± 0.6/0.6/0.5 m)")
    args = ap.parse_args(argv)
    from envs.fetch import Fetch

    env = Fetch()
    os.makedirs(args.out, exist_ok=True)
    for name, (g, s) in goal_curves(env.initial_grip, args.reach).items():
        env.validate_goal_views(g, trajectory=True)
        path = os.path.join(args.out, f"{name}.npy")
        np.save(path, g)
        print(f"{path}: shape {list(g.shape)}, scale {s:.4f}, min {g[0].min(0).round(3).tolist()}, "
              f"max {g[0].max(0).round(3).tolist()}")


if __name__ == "__main__":
    main()
