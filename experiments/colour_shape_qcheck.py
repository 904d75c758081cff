"""π_θ's critic on one colour_shape goal: Q(s̃_0, actor's action) against Q(s̃_0, a full step toward the goal's object).

    python -m experiments.colour_shape_qcheck RUN_DIR COMBO   # COMBO: 0 red circle, 1 red square, 2 blue circle, 3 blue square

On 200 eval layouts that hold the goal's object (deterministic actor, min over the twin critics).
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from gpim_jax.sac import SAC
from gpim_jax.train import load_run

N = 200


def main(run_dir, combo):
    gpim, state = load_run(run_dir)
    env, sac, p, c = gpim.env, gpim.theta_sac, state.theta.params, int(combo)
    s0, _ = jax.jit(lambda k: env.eval_tasks(k, N))(jax.random.PRNGKey(123))
    combos = s0.pipeline_state["combos"]
    has = np.asarray((combos == c).any(-1))
    goals = gpim.render(env.view_of_combo(jnp.full((N,), c)))
    feat = SAC.join(s0.obs, sac.encode_goal(p["encoder"], goals))
    a_actor = sac.act_from_features(p, feat, jax.random.PRNGKey(0), deterministic=True)
    obj = s0.pipeline_state["obj_pos"][jnp.arange(N), jnp.argmax(combos == c, -1)]
    d = obj - s0.pipeline_state["agent"]
    a_goal = d / jnp.maximum(jnp.abs(d).max(-1, keepdims=True), 1e-6)  # a full-speed step toward the goal's object
    q_actor, q_goal = (np.asarray(sac.q_values(p["critic"], feat, a)).min(0)[has] for a in (a_actor, a_goal))
    print("goal", c, "layouts", has.sum(), "mean Q(actor action)", q_actor.mean().round(2),
          "mean Q(toward goal object)", q_goal.mean().round(2), "frac Q(toward goal) > Q(actor)",
          (q_goal > q_actor).mean().round(2))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
