"""Issue 5, P4 with a cold compile for every GPIM row: each (N, goal mode) row of
``benchmarks.gpu`` alone in its own process.

XLA reuses autotuning results within a process, so in one ``python -m benchmarks.gpu`` run only
the first GPIM row compiles cold (its ``ratios.P4_cold_rows``). This runs ``python -m
benchmarks.gpu --envs N --goal-modes M --parts gpim --gpim-calls 2`` once per row and repeat,
each in a fresh process. Before each row it times a fixed pure-Python loop in this process
(``probe_s``): the host CPU's speed at that moment. On the GPU machines the compile follows it
(sessions 56–57, ``benchmarks/s57/README.md``). Then it prints every row and P4, the worst row.

    python -m benchmarks.p4_cold [--envs 128,1024,2048] [--goal-modes state,image] [--repeat 1]
        [--out P4.json] [--row-timeout-s 300] [-- ARGS for every benchmarks.gpu row, e.g. --xla-defaults]

Without a GPU the rows are benchmarks.gpu's small CPU version at these N (the compile figures are
then CPU figures, not P4's).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Callable, Optional, Sequence

P4_TARGET_S = 30.0
_GOAL_RENDERS = ("state", "image")


def cpu_probe() -> float:
    """Seconds for a fixed pure-Python loop (benchmarks/s56/rows.sh's probe)."""
    t = time.perf_counter()
    sum(i * i for i in range(10**7))
    return time.perf_counter() - t


def row_command(n: int, mode: str, out: str, extra: Sequence[str] = ()) -> list:
    """The child process's command line for one cold row (two train calls: the first a warm-up)."""
    return [sys.executable, "-m", "benchmarks.gpu", "--envs", str(n), "--goal-modes", mode, "--parts", "gpim",
            "--gpim-calls", "2", "--out", out, *extra]


def run_child(cmd: Sequence[str], out: str, timeout_s: float) -> dict:
    """Run one row's process; its JSON (benchmarks.gpu writes it after each measurement, so a row
    that finished before a timeout still counts), or ``{"error": ...}`` if there is none."""
    try:
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout_s)
        why = f"rc {p.returncode}, no JSON: {p.stdout.strip().splitlines()[-1:] or ''}"
    except subprocess.TimeoutExpired:
        why = f"timed out after {timeout_s:.0f} s"
    try:
        with open(out) as f:
            return json.load(f)
    except FileNotFoundError:
        return {"error": why}
    except ValueError as e:
        return {"error": f"{why.split(',')[0]}, unreadable JSON ({e})"}


def row_record(result: dict, n: int, mode: str, rep: int, probe_s: float) -> dict:
    """One row's figures from its process's JSON."""
    rec = {"n": n, "goal_mode": mode, "repeat": rep, "probe_s": round(probe_s, 3)}
    row = result.get("rows", {}).get(f"gpim_{mode}/{n}")
    if not row or not row.get("ok"):
        return {**rec, "error": result.get("error") or (row or {}).get("error") or "row missing"}
    dev = result.get("device", {})
    return {**rec, "lower_s": row["lower_s"], "xla_s": row["compile_s"], "compile_total_s": row["compile_total_s"],
            "steady_call_s": row["steady_call_s"], "env_steps_per_s": row["env_steps_per_s"],
            "device_kind": dev.get("device_kind"), "host_cpu_model": dev.get("host_cpu_model"),
            "xla_flags": dev.get("xla_flags")}


def summarize(records: Sequence[dict]) -> dict:
    """P4 over the rows that compiled: the worst one, against the 30 s target."""
    ok = [r for r in records if "compile_total_s" in r]
    out = {"rows": list(records), "target_s": P4_TARGET_S, "rows_ok": len(ok), "rows_failed": len(records) - len(ok)}
    if ok:
        worst = max(ok, key=lambda r: r["compile_total_s"])
        totals = [r["compile_total_s"] for r in ok]
        out.update(P4=worst["compile_total_s"], P4_row=f"gpim_{worst['goal_mode']}/{worst['n']}",
                   P4_pass=worst["compile_total_s"] <= P4_TARGET_S and not out["rows_failed"],
                   min_s=min(totals), mean_s=sum(totals) / len(totals),
                   above_target=sum(t > P4_TARGET_S for t in totals))
    return out


def run_rows(envs: Sequence[int], modes: Sequence[str], repeat: int, extra: Sequence[str] = (), *,
             runner: Callable[[list, str], dict], probe: Optional[Callable[[], float]] = None,
             log: Callable[[str], None] = print, on_row: Optional[Callable[[dict], None]] = None) -> dict:
    """Every (repeat, N, goal mode) row in its own process (``runner(cmd, out_path) -> JSON``);
    ``on_row(summary so far)`` after each (the CLI rewrites its JSON there, so a killed run keeps
    the rows it measured)."""
    probe = probe or cpu_probe
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeat):
            for n in envs:
                for mode in modes:
                    out = os.path.join(tmp, f"{rep}_{n}_{mode}.json")
                    probe_s = probe()
                    rec = row_record(runner(row_command(n, mode, out, extra), out), n, mode, rep, probe_s)
                    records.append(rec)
                    log(format_row(rec))
                    if on_row is not None:
                        on_row(summarize(records))
    return summarize(records)


def format_row(r: dict) -> str:
    head = f"| {r['repeat']} | {r['n']} | {r['goal_mode']} | {r['probe_s']:.3f} |"
    if "error" in r:
        return f"{head} failed: {r['error']} | | |"
    return (f"{head} {r['compile_total_s']:.1f} ({r['lower_s']:.1f} + {r['xla_s']:.1f}) | "
            f"{r['steady_call_s']:.3f} | {r['env_steps_per_s']:,.0f} |")


def format_summary(s: dict) -> str:
    if not s["rows_ok"]:
        return f"P4: no row compiled ({s['rows_failed']} failed)"
    dev = next(r for r in s["rows"] if "compile_total_s" in r)
    return (f"P4 (worst cold row) {s['P4']:.1f} s ({s['P4_row']}): {'pass' if s['P4_pass'] else 'FAIL'} (≤ {s['target_s']:.0f} s); "
            f"{s['rows_ok']} rows {s['min_s']:.1f}–{s['P4']:.1f} s, mean {s['mean_s']:.1f} s, "
            f"{s['above_target']} above {s['target_s']:.0f} s, {s['rows_failed']} failed; "
            f"{dev['device_kind']}, host CPU {dev['host_cpu_model']!r}"
            + (" (a CPU run: these are not GPU compile figures)" if dev["device_kind"] == "cpu" else ""))


def _positive_ints(text: str) -> tuple:
    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}") from None
    if not vals or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}")
    return vals


def parse_args(argv: Optional[Sequence[str]] = None):
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(prog="python -m benchmarks.p4_cold", description=__doc__.split("\n\n")[0],
                                epilog="Arguments after -- go to every benchmarks.gpu row, e.g. -- --xla-defaults.")
    p.add_argument("--envs", type=_positive_ints, default=(128, 1024, 2048), help="envs per policy, comma-separated")
    p.add_argument("--goal-modes", type=lambda t: tuple(x for x in t.split(",") if x.strip()), default=("state", "image"))
    p.add_argument("--repeat", type=int, default=1, help="rounds over every row")
    p.add_argument("--row-timeout-s", type=float, default=300.0)
    p.add_argument("--out", default="")
    a = p.parse_args(argv)
    from benchmarks.gpu import split_mode  # the goal modes benchmarks.gpu accepts

    bad = [m for m in a.goal_modes if split_mode(m)[0] not in _GOAL_RENDERS]
    if bad or not a.goal_modes:
        p.error(f"unknown goal mode {', '.join(bad) or '(none)'}: state or image, optionally with a variant suffix")
    if a.repeat < 1:
        p.error(f"--repeat must be >= 1, got {a.repeat}")
    if a.row_timeout_s <= 0:
        p.error(f"--row-timeout-s must be > 0, got {a.row_timeout_s}")
    own = ("--out", "--envs", "--goal-modes", "--parts")
    if any(arg.split("=", 1)[0] in own for arg in extra):
        p.error("the args after -- must not set --out, --envs, --goal-modes or --parts (this command sets them per row)")
    a.extra = extra
    return a


def main(argv: Optional[Sequence[str]] = None) -> dict:
    a = parse_args(argv)
    print("| repeat | N | goal mode | probe s | cold compile s (lower + XLA) | steady call s | env steps/s |")
    print("|---:|---:|---|---:|---:|---:|---:|", flush=True)
    command = "python -m benchmarks.p4_cold " + " ".join(sys.argv[1:] if argv is None else argv)

    def write(summary):
        if a.out:
            with open(a.out, "w") as f:
                json.dump({"command": command, **summary}, f, indent=2)

    summary = run_rows(a.envs, a.goal_modes, a.repeat, a.extra,
                       runner=lambda cmd, out: run_child(cmd, out, a.row_timeout_s),
                       log=lambda m: print(m, flush=True), on_row=write)
    print(format_summary(summary))
    if a.out:
        print(f"JSON: {a.out}")
    return {"command": command, **summary}


if __name__ == "__main__":
    main()
