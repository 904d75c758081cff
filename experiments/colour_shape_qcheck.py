"""π_θ's critic on one colour_shape goal: Q(s̃_0, actor's action) against Q(s̃_0, a full step toward the goal's object).

    python -m experiments.colour_shape_qcheck RUN_DIR COMBO   # COMBO: 0 red circle, 1 red square, 2 blue circle, 3 blue square

On 200 eval layouts that hold the goal's object (deterministic actor, min over the twin critics).
"""
import sys, jax, jax.numpy as jnp, numpy as np
from gpim_jax.train import load_run
from gpim_jax.sac import SAC
def main(run_dir, combo):
    gpim, state = load_run(run_dir); env = gpim.env; c = int(combo)
    s0, _ = jax.jit(lambda k: env.eval_tasks(k, 200))(jax.random.PRNGKey(123))
    combos = np.asarray(s0.pipeline_state["combos"]); has = (combos == c).any(-1)
    sac = gpim.theta_sac; p = state.theta.params
    gv = env.view_of_combo(jnp.full((200,), c))
    feat = SAC.join(s0.obs, sac.encode_goal(p["encoder"], gpim.render(gv)))
    a_pi = sac.act_from_features(p, feat, jax.random.PRNGKey(0), True)
    pos = s0.pipeline_state["obj_pos"]; idx = jnp.argmax(s0.pipeline_state["combos"] == c, -1)
    d = pos[jnp.arange(200), idx] - s0.pipeline_state["agent"]
    a_goal = d / jnp.maximum(jnp.abs(d).max(-1, keepdims=True), 1e-6)  # full-speed step toward the goal object
    q = lambda a: np.asarray(sac.q_values(p["critic"], feat, a)).min(0) if np.asarray(sac.q_values(p["critic"], feat, a)).ndim > 1 else np.asarray(sac.q_values(p["critic"], feat, a))
    qp, qg = q(a_pi), q(a_goal)
    print("goal", c, "layouts", has.sum(), "mean Q(actor action)", qp[has].mean().round(2), "mean Q(toward goal object)", qg[has].mean().round(2),
          "frac Q(toward goal) > Q(actor)", (qg > qp)[has].mean().round(2))

if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
