import time, sys, jax, jax.numpy as jnp
from envs import make_env
env = make_env("halfcheetah", backend="mjx")
B = 16
keys = jax.random.split(jax.random.PRNGKey(0), B)
s1 = jax.eval_shape(env.reset, keys[0])
sB = jax.eval_shape(jax.vmap(env.reset), keys)
s2B = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct((2,) + x.shape, x.dtype), sB)
a = jnp.zeros((env.action_size,))
which = sys.argv[1]
f, args = {"single": (env.step, (s1, a)), "vmap": (jax.vmap(env.step), (sB, jnp.zeros((B, env.action_size)))),
           "nested": (jax.vmap(jax.vmap(env.step)), (s2B, jnp.zeros((2, B, env.action_size)))),
           # (session 52) the step traced once as its own jit, then batched twice: no faster here
           "nested_jit": (jax.vmap(jax.vmap(jax.jit(env.step))), (s2B, jnp.zeros((2, B, env.action_size))))}[which]
t = time.perf_counter(); tr = jax.jit(f).trace(*args); t1 = time.perf_counter(); lo = tr.lower(); t2 = time.perf_counter()
print(which, "trace", round(t1 - t, 2), "lower", round(t2 - t1, 2))
