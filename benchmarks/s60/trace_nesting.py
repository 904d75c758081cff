"""How long JAX takes to trace halfcheetah's env step (the mjx backend) unbatched, under one vmap,
under the rollout's nested vmap ([2, B]: π_μ's and π_θ's envs) and as vmap(jit(vmap(step))), each
in a fresh process (nothing cached). Tracing is host work on the P4 critical path (the rollout's
lowering, before its XLA compile starts), so this CPU measures it.

    python benchmarks/s60/trace_nesting.py [--envs 2048] [--out X.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import sys, time, jax, jax.numpy as jnp
from envs import make_env
mode, n = sys.argv[1], int(sys.argv[2])
env = make_env("halfcheetah", backend="mjx")
s = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
a = jax.ShapeDtypeStruct((env.action_size,), jnp.float32)
stack = lambda x, k: jax.tree_util.tree_map(lambda y: jax.ShapeDtypeStruct((k,) + y.shape, y.dtype), x)
fn, args = {
    "unbatched": (env.step, (s, a)),
    "vmap": (jax.vmap(env.step), (stack(s, 2 * n), stack(a, 2 * n))),
    "nested": (jax.vmap(jax.vmap(env.step)), (stack(stack(s, n), 2), stack(stack(a, n), 2))),
    "vmap_jit_vmap": (jax.vmap(jax.jit(jax.vmap(env.step))), (stack(stack(s, n), 2), stack(stack(a, n), 2))),
}[mode]
t = time.perf_counter()
jax.jit(fn).trace(*args)
print(time.perf_counter() - t)
"""
MODES = ("unbatched", "vmap", "nested", "vmap_jit_vmap")


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=2048, help="B, envs per policy")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    res = {"envs": a.envs, "trace_s": {}}
    for mode in MODES:
        out = subprocess.run([sys.executable, "-c", CHILD, mode, str(a.envs)], capture_output=True, text=True, check=True)
        res["trace_s"][mode] = round(float(out.stdout.strip().splitlines()[-1]), 2)
        print(f"{mode}: {res['trace_s'][mode]:.2f} s", flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=2)
    return res


if __name__ == "__main__":
    main()
