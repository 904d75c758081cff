"""What π_θ's object attention prefers in a colour_shape run with object-attention networks.

    python -m experiments.colour_shape_attention RUN_DIR

For each of the four goals (red circle, red square, blue circle, blue square: rows) prints the
goal features π_θ gets (the code, or the encoder's z for image goals), then, for the actor and
each critic head, the attention score gᵀ (A ⊙ mask) f_o + bᵀ f_o of each object kind o (columns,
same order) and the softmax weights over a scene holding all four. A diagonal score matrix
(each goal prefers its own object, the held-out blue circle included) is the attention that
composes colour and shape; an actor whose rows all prefer one object reaches goals some other
way (the state MLP reading identity-indexed slots, ``sac.attention_hide_identity``).
"""

from __future__ import annotations

import sys

import jax.numpy as jnp
import numpy as np

from envs.colour_shape import COLOURS, SHAPES, NUM_COMBOS
from gpim_jax.train import load_run

NAMES = ("RC", "RS", "BC", "BS")


def combo_features() -> np.ndarray:
    """``[4, F]``: the object features (colour one-hot ++ shape one-hot) of each combination."""
    nc, ns = len(COLOURS), len(SHAPES)
    f = np.zeros((NUM_COMBOS, nc + ns), np.float32)
    for c in range(NUM_COMBOS):
        f[c, c // ns] = 1.0
        f[c, nc + c % ns] = 1.0
    return f


def attention_tables(run_dir) -> dict:
    """``{"goal_features": [4, G], "<net>": {"score": [4, 4], "weights": [4, 4]}}`` of a run."""
    gpim, state = load_run(run_dir)
    sac = gpim.theta_sac
    if sac.slots is None:
        raise ValueError(f"{run_dir}: π_θ has no object attention (sac.object_attention / theta_object_attention)")
    params = state.theta.params
    goals = gpim.render(gpim.env.view_of_combo(jnp.arange(NUM_COMBOS)))
    z = np.asarray(sac.encode_goal(params["encoder"], goals))
    feats = combo_features()
    mask = np.ones((z.shape[-1], feats.shape[-1]), np.float32) if sac.goal_mask is None else np.asarray(sac.goal_mask)
    out = {"goal_features": z}
    for net in ("actor", "critic"):
        heads = sorted(k for k in params[net]["params"] if k.startswith("ObjectAttention_"))
        for h in heads:
            p = params[net]["params"][h]
            score = z @ (np.asarray(p["A"]) * mask) @ feats.T + feats @ np.asarray(p["b"])
            w = np.exp(score - score.max(-1, keepdims=True))
            out[f"{net}/{h}"] = {"score": score, "weights": w / w.sum(-1, keepdims=True)}
    return out


def main(run_dir: str) -> None:
    tables = attention_tables(run_dir)
    np.set_printoptions(precision=2, suppress=True, linewidth=120)
    print("goal features (rows RC RS BC BS):")
    print(tables.pop("goal_features"))
    for name, t in tables.items():
        print(f"{name}: score[goal, object] and softmax weights over RC RS BC BS")
        for g, s, w in zip(NAMES, t["score"], t["weights"]):
            print(f"  goal {g}  score {np.array2string(s)}  weights {np.array2string(w)}  -> {NAMES[int(s.argmax())]}")


if __name__ == "__main__":
    main(sys.argv[1])
