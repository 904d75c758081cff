"""Where the test suite's time goes in XLA: a pytest plugin that logs every XLA compile (test,
seconds, program name, a hash of the program's text), and a summary of the logs.

    GPIM_COMPILE_LOG_DIR=/tmp/clog JAX_PLATFORMS=cpu python -m pytest tests -q -p no:cacheprovider \\
        -n 2 --dist loadgroup -p benchmarks.suite_compile_log
    python -m benchmarks.suite_compile_log /tmp/clog

The summary: compiles and their seconds (large ones, over 0.5 s, and small ones, mostly single
eager ops), seconds per program name, the tests that compile longest, and the seconds spent
compiling a program already compiled earlier in the run (same text). Cache hits of the suite's
persistent compilation cache are loads, not compiles, and are not logged. Hashing each program's
text slows the run a little; compare its wall time only with another logged run.
"""

from __future__ import annotations

import collections
import glob
import hashlib
import json
import os
import sys
import time

ENV = "GPIM_COMPILE_LOG_DIR"


def pytest_configure(config):
    out_dir = os.environ.get(ENV)
    if not out_dir:
        return
    import jax._src.compiler as compiler

    os.makedirs(out_dir, exist_ok=True)
    plain = compiler.backend_compile_and_load
    log = open(os.path.join(out_dir, f"log_{os.getpid()}.jsonl"), "a")

    def logged(backend, module, *args, **kwargs):
        t = time.perf_counter()
        result = plain(backend, module, *args, **kwargs)
        dt = time.perf_counter() - t
        text = module.operation.get_asm(large_elements_limit=20, enable_debug_info=False)
        attrs = module.operation.attributes
        log.write(json.dumps({
            "test": os.environ.get("PYTEST_CURRENT_TEST", "?").rsplit(" (", 1)[0], "s": dt,
            "name": str(attrs["sym_name"]).strip('"') if "sym_name" in attrs else "?",
            "hash": hashlib.sha1(text.encode()).hexdigest()[:16]}) + "\n")
        log.flush()
        return result

    compiler.backend_compile_and_load = logged


def summarize(rows: list, top: int = 15) -> dict:
    large = [r for r in rows if r["s"] > 0.5]
    seen, repeat_s, repeats = set(), 0.0, 0
    for r in rows:
        if r["hash"] in seen:
            repeat_s, repeats = repeat_s + r["s"], repeats + 1
        seen.add(r["hash"])
    by_name, by_test = collections.Counter(), collections.Counter()
    for r in rows:
        by_name[r["name"]] += r["s"]
        by_test[r["test"]] += r["s"]
    small = len(rows) - len(large)
    small_s = sum(r["s"] for r in rows) - sum(r["s"] for r in large)
    return {
        "compiles": len(rows), "compile_s": round(sum(r["s"] for r in rows), 1),
        "large": len(large), "large_s": round(sum(r["s"] for r in large), 1),
        "small": small, "small_s": round(small_s, 1), "small_ms_each": round(1000 * small_s / max(small, 1), 1),
        "repeated": repeats, "repeated_s": round(repeat_s, 1),
        "by_name": {k: round(v, 1) for k, v in by_name.most_common(top)},
        "by_test": {k: round(v, 1) for k, v in by_test.most_common(top)},
    }


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not os.path.isdir(argv[0]):
        sys.exit("usage: python -m benchmarks.suite_compile_log LOG_DIR (the run's GPIM_COMPILE_LOG_DIR)")
    rows = [json.loads(line) for f in sorted(glob.glob(os.path.join(argv[0], "log_*.jsonl"))) for line in open(f)]
    print(json.dumps(summarize(rows), indent=1))


if __name__ == "__main__":
    main()
