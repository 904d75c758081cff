"""How long a fresh ``train()`` takes to its first train call's end, with the train call compiled
on a second thread while the state's init compiles and runs (``overlap_compile``, the default)
and without: one call of training, each setting in its own process, alternating.

    python benchmarks/s60/startup.py [--env nav2d] [--repeats 2] [--split-call] [--out X.json]

Each process trains the env's preset for exactly one train call in a fresh run directory and
reports the wall time of ``train()`` (config check, init, compile, one call, its eval, checkpoint
and plot: the same work in both settings) with JAX's persistent cache off.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import dataclasses, json, sys, time
from gpim_jax.config import preset
from gpim_jax.train import train
env, overlap, split = sys.argv[1], sys.argv[2] == "1", sys.argv[3] == "1"
cfg = preset(env)
cfg = dataclasses.replace(cfg, total_env_steps=1)  # one train call
t = time.perf_counter()
s = train(cfg, sys.argv[4], log=lambda _: None, overlap_compile=overlap, split_call=split or None)
print(json.dumps({"wall_s": time.perf_counter() - t, "env_steps": s["env_steps"]}))
"""


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="nav2d")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--split-call", action="store_true", help="the split call (the GPU's) instead of the CPU's one program")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    env = {**os.environ, "GPIM_JIT_CACHE": "off", "JAX_ENABLE_COMPILATION_CACHE": "false"}
    rows = []
    for r in range(a.repeats):
        for overlap in (True, False):
            with tempfile.TemporaryDirectory() as d:
                out = subprocess.run([sys.executable, "-c", CHILD, a.env, str(int(overlap)), str(int(a.split_call)),
                                      os.path.join(d, "run")], env=env, capture_output=True, text=True, check=True)
            row = {"repeat": r, "overlap_compile": overlap, **json.loads(out.stdout.strip().splitlines()[-1])}
            rows.append(row)
            print(row, flush=True)
    mean = {o: sum(x["wall_s"] for x in rows if x["overlap_compile"] == o) / a.repeats for o in (True, False)}
    res = {"env": a.env, "split_call": a.split_call, "rows": rows,
           "mean_wall_s": {"overlap": mean[True], "sequential": mean[False]}, "saved_s": mean[False] - mean[True]}
    print(json.dumps(res["mean_wall_s"]), f"saved {res['saved_s']:.2f} s")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=2)
    return res


if __name__ == "__main__":
    main()
