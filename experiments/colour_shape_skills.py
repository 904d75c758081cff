"""Which object each π_μ skill of a colour_shape run ends at, and π_θ's success on π_μ's goals.

    python -m experiments.colour_shape_skills RUN_DIR

Prints, for deterministic and sampled π_μ (256 episodes, skills in turn), the fraction of
episodes that end at an object, a [skill × combination] count matrix of where they end (rows:
skills; columns: red circle, red square, blue circle, blue square), and π_θ's success on the
valid ones among those goals; then q_φ(·|what it sees) at each of the four objects and at none
(rows: red circle, red square, blue circle, blue square, nowhere; columns: skills); then, per
goal combination, on the 200 eval layouts that hold it, π_θ's success (deterministic π_θ), where
it ends, and the posterior reward (``theta_reward="posterior"``) at each object and at none.
(Before session 14 the per-goal success line came from a separate 50-layout rollout.)
"""
import sys, jax, jax.numpy as jnp, numpy as np
from gpim_jax.train import load_run
def main(run_dir):
    gpim, state = load_run(run_dir)
    K = gpim.config.num_skills
    n = 256
    skill = jnp.arange(n) % K
    for det in (True, False):
        traj = jax.jit(lambda p, k: gpim.rollout_mu(p, skill, k, deterministic=det))(state.mu.params, jax.random.PRNGKey(1))
        v = np.asarray(traj.next_view[-1])
        at = v.min(-1) <= 0.5
        combo = v.argmin(-1)
        print("deterministic" if det else "sampled", "at an object:", at.mean().round(2))
        M = np.zeros((K, 4), int)
        for s, c, a in zip(np.asarray(skill), combo, at):
            if a: M[s, c] += 1
        print(M)
        # θ given those goals
        gv = traj.next_view[-1]
        tt = jax.jit(lambda p, k: gpim.rollout_theta(p, gv, k, deterministic=True))(state.theta.params, jax.random.PRNGKey(2))
        tv = np.asarray(tt.next_view[-1])
        ok = at
        print("theta success on valid goals:", np.mean((np.take_along_axis(tv, combo[:, None], 1)[:, 0] <= 1.0)[ok]).round(2),
              "theta at any object:", (tv.min(-1) <= 0.5).mean().round(2))

    env = gpim.env
    views = jnp.concatenate([env.view_of_combo(jnp.arange(4)), jnp.full((1, 4), 5.0)])
    q = np.asarray(jnp.exp(gpim.disc.log_probs(state.disc.params, gpim.disc_view(views))))
    print("q_phi(skill | object):")
    for name, row in zip(("red circle", "red square", "blue circle", "blue square", "nowhere"), q):
        print(f"  {name:12s}", " ".join(f"{x:.2f}" for x in row))
    # per goal, on the 200 eval layouts that hold it: π_θ's success (deterministic), where it ends,
    # and the posterior reward Σ_ω q_φ(ω|goal's object)·[log q_φ(ω|view) − log p(ω)]
    # (theta_reward "posterior") at each object
    s0, _ = jax.jit(lambda k: env.eval_tasks(k, 200))(jax.random.PRNGKey(123))
    combos = np.asarray(s0.pipeline_state["combos"])
    at_objects = gpim.disc_view(views)
    roll = jax.jit(lambda p, gv, k: gpim.rollout_theta(p, gv, k, deterministic=True, s0=s0))  # one compile
    rates, lines = [], []
    for c, name in enumerate(("red circle", "red square", "blue circle", "blue square")):
        gv = env.view_of_combo(jnp.full((200,), c))
        tt = roll(state.theta.params, gv, jax.random.PRNGKey(124))
        v = np.asarray(tt.next_view[-1])
        has = (combos == c).any(-1)
        rates.append((v[:, c] <= 1.0)[has].mean() if has.any() else float("nan"))
        end = np.where(v.min(-1) <= 0.5, v.argmin(-1), 4)[has]
        r = gpim.disc.posterior_reward(state.disc.params, at_objects, gpim.disc_view(env.view_of_combo(jnp.full((5,), c))),
                                       jnp.asarray(True))
        lines.append(f"goal {name:12s} theta ends at RC/RS/BC/BS/none: {np.bincount(end, minlength=5)}"
                     f"  posterior reward there: {np.round(np.asarray(r), 2)}")
    print("theta success per goal (layouts holding it):", " ".join(f"{r:.2f}" for r in rates))
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1])
