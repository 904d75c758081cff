"""Where a GPIM train call's compile time goes (issue 5, P4): lower + compile of its parts.

    python -m benchmarks.compile_profile [--env halfcheetah] [--backend mjx] [--envs 8]
        [--parts reset,step,step_nested,sac,train_call] [--env-kwargs '{"template_reset": false}']

Compiles, each on its own and ahead of time (``jit(...).trace(...).lower().compile()``): the
env's reset and step vmapped over 2·N envs (``step``: one vmap over the flat ``[2N]`` batch, as
``lockstep_layout="flat"`` steps it; ``step_nested``: a vmap of a vmap over ``[2, N]``, as the
default ``nested`` layout does), one SAC update of the env's GPIM config, and the whole train
call (one train step); prints, per part, the seconds of tracing + lowering and of XLA's compile
and the traced program's size (``eqns``: jaxpr equations, those of sub-jaxprs included), as
JSON. Run each compared part in its own process when timing: JAX caches traces within one. The parts overlap (the train call contains the others), so they do not add up; they say
which parts are expensive to compile. Small networks and update counts by default: the update
count does not change the program (it is a scan), the widths change it little.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp

from envs import make_env
from gpim_jax.config import ConfigError, json_object, preset, with_overrides
from gpim_jax.sac import Obs, Transition
from gpim_jax.train_step import GPIM, init_state, make_train_call


PARTS = {"reset", "step", "step_nested", "sac", "train_call"}


def jaxpr_eqns(jaxpr) -> int:
    """Equations of ``jaxpr``, counting those of the sub-jaxprs (scan / cond / jit bodies) too."""
    n = 0
    for eqn in jaxpr.eqns:
        n += 1
        for v in eqn.params.values():
            for sub in v if isinstance(v, (tuple, list)) else (v,):
                inner = getattr(sub, "jaxpr", sub)  # a ClosedJaxpr holds its Jaxpr in .jaxpr
                if hasattr(inner, "eqns"):
                    n += jaxpr_eqns(inner)
    return n


def timed_compile(fn, *args) -> dict:
    t0 = time.perf_counter()
    traced = (fn if hasattr(fn, "trace") else jax.jit(fn)).trace(*args)
    lowered = traced.lower()
    t1 = time.perf_counter()
    lowered.compile()
    t2 = time.perf_counter()
    return {"lower_s": round(t1 - t0, 2), "compile_s": round(t2 - t1, 2), "total_s": round(t2 - t0, 2),
            "eqns": jaxpr_eqns(traced.jaxpr.jaxpr)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="halfcheetah")
    ap.add_argument("--backend", default="mjx", help="brax backend of a MuJoCo env")
    ap.add_argument("--envs", type=int, default=8, help="envs per policy")
    ap.add_argument("--overrides", default="{}", help="JSON overrides of the env preset")
    ap.add_argument("--env-kwargs", default="{}", help='JSON keyword arguments of the env, e.g. \'{"template_reset": false}\'')
    ap.add_argument("--parts", default="reset,step,sac,train_call",
                    help=f"which parts to compile (comma-separated, of {', '.join(sorted(PARTS))})")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    if parts - PARTS:
        ap.error(f"unknown parts {sorted(parts - PARTS)}; choose from {sorted(PARTS)}")
    try:
        env_kwargs = json_object(args.env_kwargs, "--env-kwargs")
        overrides = json_object(args.overrides, "--overrides")
        cfg = with_overrides(preset(args.env), {"num_envs": args.envs, "updates_per_step": 2, "steps_per_call": 1,
                                                "sac": {"hidden": 64, "batch_size": 32}, **overrides})
    except ConfigError as e:
        ap.error(str(e))
    kwargs = {"backend": args.backend} if args.env in ("halfcheetah", "swimmer") else {}
    env = make_env(args.env, **kwargs, **env_kwargs)
    gpim = GPIM(cfg, env)
    n2 = 2 * args.envs
    keys = jax.random.split(jax.random.PRNGKey(0), n2)
    out = {"env": args.env, "backend": getattr(env, "backend", None), "envs_per_policy": args.envs,
           "device": str(jax.devices()[0].device_kind), "jax": jax.__version__,
           "xla_flags": os.environ.get("XLA_FLAGS", ""), "overrides": overrides,
           "env_kwargs": env_kwargs}
    if "reset" in parts:
        out["reset_2N"] = timed_compile(jax.vmap(env.reset), keys)
    if "step" in parts:
        states = jax.eval_shape(jax.vmap(env.reset), keys)
        actions = jnp.zeros((n2, env.action_size))
        out["step_2N"] = timed_compile(jax.vmap(env.step), states, actions)
    if "step_nested" in parts:
        states = jax.eval_shape(jax.vmap(env.reset), keys)
        pair = lambda x: jax.ShapeDtypeStruct((2, args.envs) + x.shape[1:], x.dtype)  # noqa: E731
        out["step_2xN_nested"] = timed_compile(jax.vmap(jax.vmap(env.step)), jax.tree_util.tree_map(pair, states),
                                               jnp.zeros((2, args.envs, env.action_size)))
    state = init_state(cfg, env)
    batch_size = cfg.sac.batch_size
    obs = Obs(state=jnp.zeros((batch_size, env.observation_size)),
              goal=jax.nn.one_hot(jnp.zeros((batch_size,), jnp.int32), cfg.num_skills))
    tr = Transition(obs=obs, action=jnp.zeros((batch_size, env.action_size)), reward=jnp.zeros(batch_size),
                    discount=jnp.ones(batch_size), next_obs=obs)
    if "sac" in parts:
        out["sac_update_mu"] = timed_compile(gpim.mu_sac.update, state.mu, tr, jax.random.PRNGKey(1))
    if "train_call" not in parts:
        print(json.dumps(out, indent=1))
        return
    out["train_call"] = {**timed_compile(make_train_call(cfg, env, 1), state),
                         "lockstep": gpim.lockstep, "lockstep_layout": cfg.lockstep_layout, "fuse": gpim.fuse}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
