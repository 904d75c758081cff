"""Where the object-attention networks of a colour_shape run look (``sac.object_attention``).

    python -m experiments.colour_shape_attention RUN_DIR

On 2000 fresh layouts: for π_θ's actor and each critic head, the mean attention weight on the
goal's own object, per goal combination (over layouts that hold it); for π_μ's actor, per skill,
the mean weight on each combination when it is present.
"""
import sys

import jax
import jax.numpy as jnp

from envs.colour_shape import COLOURS, NUM_COMBOS, SHAPES, combo_code
from gpim_jax.networks import attend_objects
from gpim_jax.train import load_run

NAMES = tuple(f"{c} {s}" for c in COLOURS for s in SHAPES)  # in combo_index order


def heads(params):
    return {k: v for k, v in params["params"].items() if k.startswith("ObjectAttention")}


def main(run_dir):
    gpim, state = load_run(run_dir)
    env = gpim.env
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
                code = combo_code(jnp.array(c))
                goal = sac.encode_goal(st.params["encoder"], jnp.broadcast_to(code, (n,) + code.shape))
                _, w, _ = attend_objects(goal, off, feats, h["A"], h["b"], sac.goal_mask)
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
    main(sys.argv[1])
