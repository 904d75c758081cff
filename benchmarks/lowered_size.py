"""How big the GPIM train call is when lowered for a GPU, with and without JAX's threefry kernel
(issue 5, P4: XLA's compile time grows with the program it is given). Runs on a CPU: JAX lowers
for CUDA without a GPU (``lower(lowering_platforms=("cuda",))``); nothing is compiled.

    python -m benchmarks.lowered_size [--env halfcheetah] [--envs 16] [--cpu-preset]
        [--overrides JSON] [--env-kwargs '{"backend": "mjx"}'] [--out X.json]

For each setting of ``jax_threefry_gpu_kernel_lowering`` (off: JAX's default, every threefry
hash as twenty unrolled rounds of integer ops; on: one custom call of JAX's CUDA kernel per hash,
session 55's candidate for the GPU default, not taken: see ``gpim_jax/xla_flags.py``) it prints the StableHLO operations of the lowered train
call (one train step), counted as XLA sees them once it inlines every function call (a function
called from k places counts k times; the bodies of loops once), constants left out, and how many
of them sit inside threefry's lowering. The default is halfcheetah's GPU preset on the mjx backend
at 16 envs per policy (the env count does not change the program, only its shapes).
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import re
import time

import jax

from envs import make_env
from gpim_jax.config import json_object, preset, with_overrides
from gpim_jax.train_step import GPIM, make_train_call

_FUNC = re.compile(r"^\s*func\.func (?:private |public )?@([\w.\-$]+)\(")
_CALL = re.compile(r"call @([\w.\-$]+)")
_OP = re.compile(r"\b(stablehlo|chlo|mhlo)\.([a-z_]+)")


def inlined_ops(mlir_text: str) -> dict:
    """``total``: operations of ``main`` with every ``func.call`` inlined (constants left out);
    ``threefry``: those inside ``threefry2x32`` functions; ``custom_calls``: the custom calls by
    target name as they appear in the text (not multiplied by the call sites of their function)."""
    own, calls, cur = {}, collections.defaultdict(collections.Counter), None
    targets = collections.Counter()
    for line in mlir_text.splitlines():
        m = _FUNC.match(line)
        if m:
            cur = m.group(1)
            own[cur] = 0
            continue
        if cur is None:
            continue
        own[cur] += sum(1 for _, op in _OP.findall(line) if op != "constant")
        for callee in _CALL.findall(line):
            calls[cur][callee] += 1
        t = re.search(r"custom_call @([\w.\-$]+)|call_target_name = \"([\w.\-$]+)\"", line)
        if t:
            targets[t.group(1) or t.group(2)] += 1

    @functools.lru_cache(maxsize=None)
    def size(f: str) -> int:
        return own.get(f, 0) + sum(n * size(c) for c, n in calls[f].items())

    def threefry(f: str, mult: int = 1) -> int:
        n = 0
        for c, k in calls[f].items():
            n += mult * k * size(c) if re.sub(r"_\d+$", "", c) == "threefry2x32" else threefry(c, mult * k)
        return n

    return {"total": size("main"), "threefry": threefry("main"), "custom_calls": dict(targets)}


def lowered_text(config, env, kernel: bool) -> str:
    """The train call's StableHLO for CUDA, with the threefry kernel lowering ``kernel``."""
    call = make_train_call(config, env, num_steps=1)
    shapes = jax.eval_shape(GPIM(config, env).init, jax.random.PRNGKey(0))
    with config_set("jax_threefry_gpu_kernel_lowering", kernel):
        return call.trace(shapes).lower(lowering_platforms=("cuda",)).as_text()


class config_set:
    """``jax.config`` setting ``name`` set to ``value`` for a ``with`` block, restored after it."""

    def __init__(self, name, value):
        self.name, self.value = name, value

    def __enter__(self):
        self.old = getattr(jax.config, self.name)
        jax.config.update(self.name, self.value)

    def __exit__(self, *exc):
        jax.config.update(self.name, self.old)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="halfcheetah")
    p.add_argument("--envs", type=int, default=16, help="envs per policy")
    p.add_argument("--cpu-preset", action="store_true", help="the env's CPU preset, not its GPU preset")
    p.add_argument("--overrides", default="{}", help="config overrides, JSON")
    p.add_argument("--env-kwargs", default='{"backend": "mjx"}', help="the env's arguments, JSON (default: the mjx backend)")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    over = {"num_envs": a.envs, "steps_per_call": 1, **json_object(a.overrides, "--overrides")}
    config = with_overrides(preset(a.env, accelerator=not a.cpu_preset), over)
    env = make_env(a.env, **json_object(a.env_kwargs, "--env-kwargs"))
    out = {"env": a.env, "num_envs": a.envs, "preset": "cpu" if a.cpu_preset else "gpu", "overrides": over,
           "jax": jax.__version__}
    for kernel in (False, True):
        t = time.perf_counter()
        counts = inlined_ops(lowered_text(config, env, kernel))
        out["kernel" if kernel else "unrolled"] = {**counts, "lower_s": round(time.perf_counter() - t, 2)}
    out["ratio"] = round(out["kernel"]["total"] / out["unrolled"]["total"], 3)
    print(json.dumps(out, indent=2))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
