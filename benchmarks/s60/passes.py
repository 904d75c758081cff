"""XLA's per-pass compile times in a log of ``TF_CPP_VMODULE=gpu_compiler=1,hlo_pass_pipeline=1``,
summed by pass per program (the thread that compiles it), the largest first.

    python benchmarks/s60/passes.py LOG[.gz] [--top 12] [--programs jit_rollout_phase,jit_learn_phase]

A thread's lines belong to the program named by its last ``GpuCompilationEnvironment of hlo_module
jit_X`` line; the autotuner's candidate compiles run on pool threads and land under ``(pool)`` (their
time is inside the parent pass, e.g. the GEMM config choice, of the program that started them).
"""

from __future__ import annotations

import argparse
import collections
import gzip
import re

_LINE = re.compile(r"^[IWE]\d{4} [\d:.]+\s+(\d+) (\S+?):\d+\] (.*)$")
_MODULE = re.compile(r"GpuCompilationEnvironment of hlo_module (\S+?):?$")
_PASS = re.compile(r"HLO pass: (\S+) time: .*?\((\d+) us\)")


def pass_times(lines) -> dict:
    """{program: Counter(pass -> µs)} from the log's lines."""
    current: dict = {}
    out: dict = collections.defaultdict(collections.Counter)
    for line in lines:
        m = _LINE.match(line)
        if not m:
            continue
        tid, _, msg = m.groups()
        mm = _MODULE.search(msg)
        if mm:
            current[tid] = mm.group(1)
            continue
        pm = _PASS.search(msg)
        if pm:
            out[current.get(tid, "(pool)")][pm.group(1)] += int(pm.group(2))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log")
    p.add_argument("--top", type=int, default=12)
    p.add_argument("--programs", default="jit_rollout_phase,jit_learn_phase")
    a = p.parse_args(argv)
    opener = gzip.open if a.log.endswith(".gz") else open
    with opener(a.log, "rt", errors="replace") as f:
        times = pass_times(f)
    for prog in a.programs.split(","):
        c = times.get(prog, collections.Counter())
        print(f"{prog}: {sum(c.values()) / 1e6:.1f} s in passes; " + ", ".join(
            f"{k} {v / 1e6:.2f}" for k, v in c.most_common(a.top)))
    return times


if __name__ == "__main__":
    main()
