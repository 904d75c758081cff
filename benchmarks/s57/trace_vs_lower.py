"""What the benchmark's ``lower_s`` is made of: tracing (Python: the jaxpr, with vmap's batching)
against MLIR lowering, for the 2048 state row's train call (halfcheetah GPU preset, mjx backend),
lowered for CUDA on a CPU. One process per run (JAX caches traces within one):

    for i in 1 2 3; do python benchmarks/s57/trace_vs_lower.py; done
    JAX_INCLUDE_FULL_TRACEBACKS_IN_LOCATIONS=0 python benchmarks/s57/trace_vs_lower.py  # one frame per op

This repo's CPU, session 57 (three runs each, alternating, then one more pair): full tracebacks
trace 3.92-5.24 s, lower 0.70-1.10 s; one frame per op trace 3.93-5.78 s, lower 0.79-1.31 s (the
StableHLO text, without debug info, 1.61 MB either way). So tracing is most of ``lower_s``, and the locations'
tracebacks do not change it measurably.
"""

import json
import time

import jax

from envs import make_env
from gpim_jax.config import preset, with_overrides
from gpim_jax.train_step import GPIM, make_train_call

OVERRIDES = {"num_envs": 2048, "steps_per_call": 1, "goal_render": "state", "theta_hindsight": 0.0,
             "disc": {"time_input": False}, "updates_per_step": 51200, "buffer_size": 1000000}

if __name__ == "__main__":
    config = with_overrides(preset("halfcheetah", accelerator=True), OVERRIDES)
    env = make_env("halfcheetah", backend="mjx")
    call = make_train_call(config, env, num_steps=1)
    shapes = jax.eval_shape(GPIM(config, env).init, jax.random.PRNGKey(0))
    t0 = time.perf_counter()
    traced = call.trace(shapes)
    t1 = time.perf_counter()
    lowered = traced.lower(lowering_platforms=("cuda",))
    t2 = time.perf_counter()
    print(json.dumps({"full_tracebacks": jax.config.jax_include_full_tracebacks_in_locations,
                      "trace_s": round(t1 - t0, 2), "lower_s": round(t2 - t1, 2),
                      "text_MB": round(len(lowered.as_text()) / 1e6, 2)}))
