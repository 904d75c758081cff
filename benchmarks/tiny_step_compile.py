"""What a test's tiny train step costs to build on CPU: init and train-step lowering and XLA
compile, with the test suite's XLA flags (tests/conftest.py) plus ``--xla-flags``, and whether
the parameters stay finite after two steps.

``python -m benchmarks.tiny_step_compile [--goal-render state] [--goal-mode trajectory]
[--unroll 2] [--xla-flags=--xla_cpu_use_fusion_emitters=false] [--cache-dir DIR]``

One process per setting: XLA reads its flags when JAX starts. ``--cache-dir`` turns JAX's
persistent compilation cache on there (as the test suite does): the first run with a new DIR
compiles and writes, a second run with the same DIR loads both programs from it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--goal-render", default="state")
    p.add_argument("--goal-mode", default="final")
    p.add_argument("--unroll", type=int, default=1)
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--xla-flags", default="", help="added to the test suite's XLA flags")
    p.add_argument("--cache-dir", default=None, help="JAX persistent compilation cache directory (default: none)")
    a = p.parse_args(argv)
    os.environ["GPIM_TEST_JIT_CACHE"] = "off"  # conftest's own per-run cache stays off
    if a.cache_dir:
        os.environ["JAX_COMPILATION_CACHE_DIR"] = a.cache_dir
        os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.3"  # the suite's threshold
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    import conftest  # noqa: F401  (sets JAX_PLATFORMS=cpu and the suite's XLA flags)

    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + a.xla_flags).strip()
    import jax
    import numpy as np

    from envs import make_env
    from gpim_jax.train_step import GPIM, make_train_step

    env = make_env("nav2d")
    cfg = conftest.tiny_config(goal_render=a.goal_render, goal_mode=a.goal_mode, updates_per_step=a.updates,
                               update_unroll=a.unroll)
    out = {"xla_flags": os.environ["XLA_FLAGS"], "goal_render": a.goal_render, "goal_mode": a.goal_mode,
           "unroll": a.unroll, "cache_dir": a.cache_dir}
    key = jax.random.PRNGKey(0)
    t = time.perf_counter()
    lowered = jax.jit(GPIM(cfg, env).init).lower(key)
    out["init_lower_s"] = time.perf_counter() - t
    t = time.perf_counter()
    state = lowered.compile()(key)
    out["init_compile_s"] = time.perf_counter() - t
    t = time.perf_counter()
    lowered = jax.jit(make_train_step(cfg, env)).lower(state)
    out["step_lower_s"] = time.perf_counter() - t
    t = time.perf_counter()
    step = lowered.compile()
    out["step_compile_s"] = time.perf_counter() - t
    for _ in range(2):
        state, _ = step(state)
    params = jax.tree_util.tree_leaves((state.mu.params, state.theta.params, state.disc.params))
    out["nonfinite_param_leaves"] = sum(int(not np.isfinite(np.asarray(x)).all()) for x in params)
    print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in out.items()}))


if __name__ == "__main__":
    main()
