"""How long tracing and lowering the halfcheetah (mjx) env step over a [2, B] batch takes in
three forms: a vmap of a vmap (``plain``, the default ``nested`` layout), the same around
``jax.jit(env.step)`` (``jit``: MJX's Python runs once, then JAX batches its jaxpr twice), and
one vmap over the [2B] reshape (``flat``, ``lockstep_layout="flat"``). Caches cleared before each;
five rounds, alternating. Runs on a CPU:

    python benchmarks/s57/step_trace_time.py

This repo's CPU, session 57 (B = 64), two runs: plain min 2.69 / 2.60 s, jit min 3.00 / 3.05 s,
flat min 2.09 / 1.95 s (every round: plain 2.60-4.03, jit 3.00-3.70, flat 1.95-2.96). So
wrapping the step in a jit does not shorten the trace.
"""

import time

import jax
import jax.numpy as jnp

from envs import make_env

if __name__ == "__main__":
    env = make_env("halfcheetah", backend="mjx")
    B = 64
    s = jax.eval_shape(lambda k: jax.vmap(jax.vmap(env.reset))(jax.random.split(k, 2 * B).reshape(2, B, -1)),
                       jax.random.PRNGKey(0))
    a = jax.ShapeDtypeStruct((2, B, env.action_size), jnp.float32)
    merge = lambda x: x.reshape((2 * B,) + x.shape[2:])  # noqa: E731
    split = lambda x: x.reshape((2, B) + x.shape[1:])  # noqa: E731
    res = {"plain": [], "jit": [], "flat": []}
    for _ in range(5):
        for name in res:
            jax.clear_caches()
            if name == "plain":
                f = jax.vmap(jax.vmap(env.step))
            elif name == "jit":
                f = jax.vmap(jax.vmap(jax.jit(env.step)))
            else:
                g = jax.vmap(env.step)
                f = lambda st, ac: jax.tree_util.tree_map(split, g(jax.tree_util.tree_map(merge, st), merge(ac)))  # noqa: E731
            t = time.perf_counter()
            jax.jit(f).trace(s, a).lower()
            res[name].append(time.perf_counter() - t)
    for k, v in res.items():
        print(k, [round(x, 2) for x in v], "min", round(min(v), 2))
