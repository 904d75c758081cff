"""What the CLI's compilation cache (gpim_jax/jit_cache.py) saves: one config trained twice by
``python -m gpim_jax train``, each in a fresh process, sharing a fresh cache directory. The first
run compiles and stores its programs; the second loads them. Prints, per run, ``first_call_s``
(the train call's compile or cache load, plus its first call) and ``wall_s`` from the run's
summary, and the entries the cache holds after each run, as JSON.

    python -m benchmarks.cli_cache                                   # make train's default (nav2d)
    python -m benchmarks.cli_cache --env halfcheetah -- --total-env-steps 51200   # extra train flags after --

Both runs use the same flags and seed; the cache is the only difference (on a CPU the second run's
history is identical, tests/test_jit_cache.py; on a GPU a seed is not bitwise repeatable, so
``eval_distance`` may differ). P4 (a cold compile) is not this.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def train_once(env_name: str, extra: list[str], run_dir: Path, cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["GPIM_JIT_CACHE"] = str(cache)
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "gpim_jax", "train", "--env", env_name, "--run-dir", str(run_dir), *extra],
                         env=env, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"error: the training run failed: {(out.stderr.strip().splitlines() or ['?'])[-1]}")
    summary = json.loads((run_dir / "summary.json").read_text())
    return {"first_call_s": summary["first_call_s"], "wall_s": summary["wall_s"],
            "process_s": round(time.perf_counter() - t, 1), "eval_distance": summary["eval_distance"],
            "cache_entries": sorted(p.name for p in cache.iterdir())}


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="nav2d")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    with tempfile.TemporaryDirectory(prefix="gpim_cli_cache_") as tmp:
        tmp = Path(tmp)
        runs = [train_once(a.env, extra, tmp / f"run{i}", tmp / "cache") for i in (1, 2)]
    import jax  # after the runs: on a GPU this process would otherwise hold memory the runs need

    result = {"env": a.env, "train_flags": extra, "device": str(jax.devices()[0].device_kind),
              "jax": jax.__version__, "first": runs[0], "second": runs[1],
              "first_call_ratio": round(runs[1]["first_call_s"] / runs[0]["first_call_s"], 3),
              "date": time.strftime("%Y-%m-%d")}
    text = json.dumps(result, indent=1)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
