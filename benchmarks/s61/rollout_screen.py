"""Issue 5, P4: the split train call's rollout program compiled alone, in one process, for a few
variants in turn, with its cold XLA compile, its trace and lowering timed, and (``--run``) its
steady call where the variant keeps the env's physics.

    python benchmarks/s61/rollout_screen.py [--envs 2048] [--goal-mode state]
        [--variants base,K,CG,ED,base,K] [--run] [--out X.json]

Variants (each on top of the GPU default's rollout options, ``ROLLOUT_GPU_OPTIONS``, and of the
command line's ``XLA_FLAGS``):
  base  the rollout program as the command line compiles it
  K     traced and lowered with JAX's threefry kernel (``jax_threefry_gpu_kernel_lowering``):
        each random draw one CUDA kernel call instead of twenty unrolled rounds of integer ops
  CG    the env's MJX solver set to CG instead of Newton (physics changes: information only)
  ED    the env's implicit Euler damping off (``mjDSBL_EULERDAMP``; physics changes: information only)

Rows of one process share nothing that XLA caches across compiles except what XLA keeps per
process (the rollout program has no GEMM autotuning here: ``xla_gpu_autotune_level`` 0). The
env's physics variants run no calls. Prints one JSON line per row and writes them all to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time

from gpim_jax.xla_flags import apply_gpu_defaults, threefry_kernel_lowering

PHYSICS = ("CG", "ED")


def make_env_for(variant: str):
    from mujoco.mjx._src.types import DisableBit, SolverType

    from envs import make_env

    env = make_env("halfcheetah", backend="mjx")
    sys_ = env._env.sys
    if variant == "CG":
        env._env.sys = sys_.tree_replace({"opt.solver": SolverType.CG})
    elif variant == "ED":
        env._env.sys = sys_.tree_replace({"opt.disableflags": sys_.opt.disableflags | DisableBit.EULERDAMP})
    return env


def main(argv=None) -> list:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=2048)
    p.add_argument("--goal-mode", default="state", choices=("state", "image"))
    p.add_argument("--variants", default="base,K,CG,ED,base,K")
    p.add_argument("--run", action="store_true", help="time 4 calls (steady: the fastest of the last 3) of each variant that keeps the physics")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    variants = a.variants.split(",")
    unknown = sorted(set(variants) - {"base", "K", *PHYSICS})
    if unknown:
        raise SystemExit(f"unknown variants {unknown}; choose from base, K, CG, ED")
    apply_gpu_defaults()

    import jax

    from benchmarks.gpu import Settings, gpim_config
    from gpim_jax.train_step import GPIM
    from gpim_jax.xla_flags import rollout_gpu_options

    options = rollout_gpu_options()
    s = Settings()  # benchmarks.gpu's GPIM row at this N and goal mode (its UTD: 0.5)
    rows, state = [], None  # (one init state serves every variant that keeps the physics)
    for i, v in enumerate(variants):
        env = make_env_for(v)
        cfg = gpim_config(s, a.envs, a.goal_mode, int(s.utd * a.envs * env.episode_length))
        gpim = GPIM(cfg, env)
        shapes = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))
        fn = jax.jit(gpim.rollout_phase, compiler_options=options or None)
        t0 = time.perf_counter()
        with threefry_kernel_lowering(v == "K"):
            traced = fn.trace(shapes)
            t1 = time.perf_counter()
            lowered = traced.lower()
        t2 = time.perf_counter()
        compiled = lowered.compile()
        t3 = time.perf_counter()
        row = {"row": i, "variant": v, "envs": a.envs, "goal_mode": a.goal_mode, "trace_s": t1 - t0,
               "lower_s": t2 - t1, "xla_s": t3 - t2, "total_s": t3 - t0, "options": options,
               "device": jax.devices()[0].device_kind}
        if a.run and v not in PHYSICS:
            if state is None:
                t = time.perf_counter()
                state = jax.block_until_ready(jax.jit(gpim.init)(jax.random.PRNGKey(0)))
                row["init_s"] = time.perf_counter() - t
            calls = []
            for _ in range(4):
                t = time.perf_counter()
                jax.block_until_ready(compiled(state))
                calls.append(time.perf_counter() - t)
            row["calls_s"] = calls
            row["steady_call_s"] = min(calls[1:])
        rows.append(row)
        print(json.dumps(row), flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rows, f, indent=2)
    return rows


if __name__ == "__main__":
    main()
