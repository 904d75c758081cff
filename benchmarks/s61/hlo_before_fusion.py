"""How big the split call's rollout program is where XLA's fusion starts, on this CPU: the
instructions of the HLO that XLA's CPU pipeline hands to its ``fusion`` pass (after its
simplifier, CSE and dead-code removal), counted by the named scope of the code they come from.

    python benchmarks/s61/hlo_before_fusion.py [--envs 16] [--depth 2] [--overrides JSON]

Parameters, tuples, bitcasts, constants and get-tuple-elements are not counted. The GPU's
pipeline differs in its later passes. The instructions it starts from are the same program's.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import re
import subprocess
import sys
import tempfile

FREE = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant"}
PLUMBING = ("while", "body", "cond", "closed_call", "pjit")

CHILD = r"""
import json, sys, jax
from envs import make_env
from gpim_jax.config import preset, with_overrides
from gpim_jax.train_step import GPIM
env = make_env("halfcheetah", backend="mjx")
cfg = with_overrides(preset("halfcheetah", accelerator=True), json.loads(sys.argv[1]))
gpim = GPIM(cfg, env)
shapes = jax.eval_shape(gpim.init, jax.random.PRNGKey(0))
jax.jit(gpim.rollout_phase).trace(shapes).lower().compile()
"""


def scope_of(op_name: str, depth: int) -> str:
    parts = [p for p in op_name.split("/") if p not in PLUMBING and not p.startswith(("vmap", "jit("))]
    if "step" in parts:  # MJX's own scopes under the env step
        return "/".join(["step"] + parts[parts.index("step") + 1:][:depth])
    return "/".join(parts[:depth])


def census(hlo_text: str, depth: int) -> dict:
    scopes, ops, total = collections.Counter(), collections.Counter(), 0
    for line in hlo_text.splitlines():
        m = re.match(r"^\s+(?:ROOT )?%?[\w.\-]+ = .*? ([a-z\-]+)\(", line)
        if not m or m.group(1) in FREE:
            continue
        total += 1
        ops[m.group(1)] += 1
        name = re.search(r'op_name="([^"]+)"', line)
        scopes[scope_of(name.group(1), depth) if name else "?"] += 1
    return {"total": total, "scopes": dict(scopes.most_common()), "ops": dict(ops.most_common(20))}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--depth", type=int, default=2, help="named-scope levels to keep")
    p.add_argument("--overrides", default="{}", help="config overrides, JSON")
    a = p.parse_args(argv)
    over = {"num_envs": a.envs, "steps_per_call": 1, **json.loads(a.overrides)}
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "JAX_PLATFORMS": "cpu",
               "XLA_FLAGS": f"--xla_dump_to={d} --xla_dump_hlo_pass_re=^fusion$"}
        subprocess.run([sys.executable, "-c", CHILD, json.dumps(over)], env=env, check=True,
                       capture_output=True, text=True)
        (path,) = glob.glob(os.path.join(d, "*jit_rollout_phase*before_fusion.txt"))
        with open(path) as f:
            res = census(f.read(), a.depth)
    print(f"{res['total']} instructions before fusion")
    for k, v in list(res["scopes"].items())[:25]:
        print(f"{v:6d} {100 * v / res['total']:5.1f}%  {k}")
    return res


if __name__ == "__main__":
    main()
