"""Where the object-attention networks of a colour_shape run look (``sac.object_attention`` or
``sac.theta_object_attention``).

    python -m experiments.colour_shape_attention RUN_DIR [--init]

(``--init``: the same tables for the networks as the run's config and seed initialise them; it
reads only ``RUN_DIR/config.json``, so it also works on the result folders, which hold no checkpoint.)

1. Per goal combination (rows red circle, red square, blue circle, blue square), the goal features
   π_θ gets (the code, or the encoder's z for image goals), then for π_θ's actor and each critic
   head the attention score gᵀ (A ⊙ mask) f_o + bᵀ f_o of each object kind o (columns, same
   order), the softmax over a scene holding all four, and the most attended kind. A diagonal
   table (each goal prefers its own object, the held-out blue circle included) is the attention
   that composes colour and shape; an actor whose rows prefer another object reaches goals some
   other way (its state MLP reading identity-indexed slots, ``sac.attention_hide_identity``).
2. On 2000 fresh layouts: for π_θ's actor and each critic head, the mean attention weight on the
   goal's own object, per goal combination (over layouts that hold it); for π_μ's actor (where it
   attends), per skill, the mean weight on each combination when it is present.
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from envs.colour_shape import COLOURS, NUM_COMBOS, SHAPES, combo_code
from gpim_jax.networks import attend_objects
from gpim_jax.train import load_run

NAMES = tuple(f"{c} {s}" for c in COLOURS for s in SHAPES)  # in combo_index order
SHORT = tuple(f"{c[0]}{s[0]}".upper() for c in COLOURS for s in SHAPES)  # RC RS BC BS


def heads(params):
    """``{name: {"A": [G, F](, "b": [F])}}``: every attention of a network, one entry per head
    (``ObjectAttention_0/h1`` where ``sac.attention_heads`` > 1)."""
    out = {}
    for k, v in params["params"].items():
        if not k.startswith("ObjectAttention"):
            continue
        if v["A"].ndim == 2:
            out[k] = v
        else:
            out.update({f"{k}/h{i}": {n: a[i] for n, a in v.items() if n in ("A", "b")}
                        for i in range(v["A"].shape[0])})
    return out


def bias_of(head, A):
    """An attention head's b; zeros where it has none (``sac.attention_bias`` false)."""
    return head["b"] if "b" in head else jnp.zeros(A.shape[-1:], A.dtype)


def score_tables(gpim, state) -> dict:
    """``{"goal_features": [C, G], "<net>/<head>": score [C goals, C object kinds]}`` of π_θ."""
    sac, st = gpim.theta_sac, state.theta
    combos = jnp.arange(NUM_COMBOS)
    goal = sac.encode_goal(st.params["encoder"], gpim.render(gpim.env.view_of_combo(combos)))
    kinds = jnp.broadcast_to(jax.vmap(combo_code)(combos), (NUM_COMBOS,) * 2 + (len(COLOURS) + len(SHAPES),))
    offsets = jnp.zeros(kinds.shape[:-1] + (gpim.env.object_slots[2],))
    out = {"goal_features": np.asarray(goal)}
    for net in ("actor", "critic"):
        for name, h in heads(st.params[net]).items():
            _, _, score = attend_objects(goal, offsets, kinds, h["A"], bias_of(h, h["A"]), sac.goal_mask)
            out[f"{net}/{name}"] = np.asarray(score)
    return out


# combo_index = 2·colour + shape, so flipping the colour is index ^ 2 and flipping the shape ^ 1
PATTERNS = {0: "diagonal", 2: "colour flip", 1: "shape flip", 3: "both flipped"}


def pattern(score) -> str:
    """What a score table [C goals, C object kinds] does to every goal: "diagonal" (each goal's
    most attended kind is its own), "colour flip" / "shape flip" / "both flipped" (the same
    factor swapped for every goal), else "other"."""
    best = np.asarray(score).argmax(-1)
    flips = {int(c) ^ int(b) for c, b in enumerate(best)}
    return PATTERNS[flips.pop()] if len(flips) == 1 else "other"


def pattern_summary(tables: dict) -> list:
    """One line per network (``actor``, ``critic/ObjectAttention_0``, ...): the pattern of each of
    its heads and how many are diagonal."""
    nets = {}
    for name, score in tables.items():
        net, _, head = name.rpartition("/h") if "/h" in name else (name, "", "0")
        nets.setdefault(net, []).append((f"h{head}", pattern(score)))
    return [f"theta {net}: {sum(p == 'diagonal' for _, p in hs)} of {len(hs)} heads diagonal ("
            + ", ".join(f"{h} {p}" for h, p in hs) + ")" for net, hs in nets.items()]


def main(run_dir, at_init: bool = False):
    if at_init:  # the networks as the run's config and seed initialise them: config.json alone
        from pathlib import Path

        from gpim_jax import checkpoint
        from gpim_jax.train import build
        from gpim_jax.train_step import init_state

        gpim = build(checkpoint.read_config(Path(run_dir)))
        state = init_state(gpim.config, gpim.env)
        print(f"(at init: seed {gpim.config.seed})")
    else:
        gpim, state = load_run(run_dir)
    env = gpim.env
    np.set_printoptions(precision=2, suppress=True, linewidth=120)
    tables = score_tables(gpim, state)
    print(f"goal features (rows {' '.join(SHORT)}):")
    print(tables.pop("goal_features"))
    for name, score in tables.items():
        print(f"theta {name}: score[goal, object] and softmax weights over {' '.join(SHORT)}")
        for g, s in zip(SHORT, score):
            w = np.exp(s - s.max())
            print(f"  goal {g}  score {np.array2string(s)}  weights {np.array2string(w / w.sum())}"
                  f"  -> {SHORT[int(s.argmax())]}")
    print("\n".join(pattern_summary(tables)))
    start, count, od, fd = env.object_slots
    s0 = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(7), 2000))
    combos = s0.pipeline_state["combos"]
    objs = s0.obs[:, start:start + count * (od + fd)].reshape(-1, count, od + fd)
    off, feats = objs[..., :od], objs[..., od:]
    n = off.shape[0]
    sac, st = gpim.theta_sac, state.theta
    for net in ("actor", "critic"):
        for name, h in heads(st.params[net]).items():
            row = []
            for c in range(NUM_COMBOS):
                has = (combos == c).any(-1)
                goal = sac.encode_goal(st.params["encoder"], gpim.render(env.view_of_combo(jnp.full((n,), c))))
                _, w, _ = attend_objects(goal, off, feats, h["A"], bias_of(h, h["A"]), sac.goal_mask)
                row.append(f"{NAMES[c]} {float(jnp.sum(w * (combos == c), -1)[has].mean()):.2f}")
            print(f"theta {net} {name}: weight on the goal's object:", " | ".join(row))
    K = gpim.config.num_skills
    for name, h in heads(state.mu.params["actor"]).items():
        for k in range(K):
            goal = jnp.broadcast_to(jax.nn.one_hot(k, K), (n, K))
            _, w, _ = attend_objects(goal, off, feats, h["A"], h["b"], None)
            per = [float(jnp.sum(w * (combos == c), -1)[(combos == c).any(-1)].mean()) for c in range(NUM_COMBOS)]
            print(f"mu actor skill {k}: weight when present:", " | ".join(f"{NAMES[c]} {per[c]:.2f}" for c in range(NUM_COMBOS)))
    for who, s in (("theta", state.theta), ("mu", state.mu)):
        if "toward" in s.params["actor"]["params"]:
            print(f"{who} actor toward c = {float(s.params['actor']['params']['toward']):.2f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) not in (1, 2) or (len(args) == 2 and args[1] != "--init"):
        raise SystemExit("usage: python -m experiments.colour_shape_attention RUN_DIR [--init]")
    main(args[0], at_init=len(args) == 2)
