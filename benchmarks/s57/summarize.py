"""Session 57's GPU figures, from the files its calls brought back (benchmarks/s57/call*/):

    python benchmarks/s57/summarize.py

1. every GPIM row of every call: its GPU, N, goal mode, PRNG impl (the tag's letter in call 1:
   A threefry2x32, the default; U unsafe_rbg; R rbg; UL unsafe_rbg + the flat layout), whether it
   compiled cold (first row of its process), the compile split into lowering and XLA, the steady
   call, env steps/s, XLA's temp buffer, and the Python probe timed before it (call 1 and 5:
   rows.sh's ``cpu_probe``, from ``stdout.txt``);
2. the targets of calls 2-4 (``benchmarks/s52/one_machine.sh``: every N in one process each, on
   one machine), and P4 over every cold row of that machine (calls 2-5);
3. call 1: each PRNG impl against the default rows of the same call.
"""

from __future__ import annotations

import glob
import json
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
IMPL = {"A": "threefry2x32", "U": "unsafe_rbg", "R": "rbg", "UL": "unsafe_rbg"}


def probes(call_dir: str) -> dict:
    """Tag -> the CPU probe printed before that row (rows.sh), from the call's stdout.txt."""
    path = os.path.join(call_dir, "stdout.txt")
    if not os.path.exists(path):
        return {}
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"^(\d+_\w+) rc=0 .*?cpu probe ([\d.]+) s", open(path).read(), re.M)}


def rows() -> list:
    out = []
    for call_dir in sorted(glob.glob(os.path.join(HERE, "call*"))):
        call, probe = os.path.basename(call_dir), probes(call_dir)
        for path in sorted(glob.glob(os.path.join(call_dir, "*.json")), key=lambda p: int(re.sub(r"\D.*", "", os.path.basename(p)) or 0)):
            d, tag = json.load(open(path)), os.path.basename(path)[:-5]
            setting = tag.split("_", 1)[1] if call == "call1_screen" else "A"
            for name, r in d["rows"].items():
                if not name.startswith("gpim") or not r.get("ok"):
                    continue
                out.append({"call": call, "tag": tag, "row": name, "gpu": d["device"]["device_kind"], "n": r["n"],
                            "impl": IMPL.get(setting, setting), "setting": setting, "cold": not r["rows_before"],
                            "lower_s": r["lower_s"], "xla_s": r["compile_s"], "total_s": r["compile_total_s"],
                            "call_s": r["steady_call_s"], "env_steps_per_s": r["env_steps_per_s"],
                            "temp_mib": r["compiled_memory"]["temp_size_in_bytes"] / 2**20, "probe_s": probe.get(tag)})
    return out


def main():
    rs = rows()
    print("| call / file | row | GPU | PRNG | cold | probe s | compile s (lower + XLA) | steady call s | env steps/s | temp MiB |")
    print("|---|---|---|---|---|---:|---:|---:|---:|---:|")
    for r in rs:
        probe = f"{r['probe_s']:.3f}" if r["probe_s"] else "—"
        print(f"| {r['call']}/{r['tag']} | {r['row']} | {r['gpu']} | {r['impl']}{' + flat' if r['setting'] == 'UL' else ''} | "
              f"{'yes' if r['cold'] else 'no'} | {probe} | {r['total_s']:.1f} ({r['lower_s']:.1f} + {r['xla_s']:.1f}) | "
              f"{r['call_s']:.3f} | {r['env_steps_per_s']:,.0f} | {r['temp_mib']:.0f} |")
    print("\nTargets, calls 2-4 (one process per N, one machine):")
    for call in ("call2_n2048", "call3_n1024", "call4_n128"):
        (path,) = glob.glob(os.path.join(HERE, call, "n*.json"))
        rat = json.load(open(path))["ratios"]
        for n, v in rat["per_n"].items():
            print(f"  N = {n}: P1 {v['P1']:.3f}, P2 {v['P2']:.3f}", end="")
        p3 = f", P3 {rat['P3']:.3f} (UTD {rat['P3_utd']})" if rat.get("P3") else ""
        print(f"{p3}, P4 (first row, cold) {rat['P4']:.1f} s")
    cold = [r for r in rs if r["cold"] and r["call"] != "call1_screen"]
    worst = max(cold, key=lambda r: r["total_s"])
    print(f"\nP4 over the {len(cold)} cold rows of calls 2-5 ({cold[0]['gpu']}): "
          f"{min(r['total_s'] for r in cold):.1f}-{worst['total_s']:.1f} s, mean {sum(r['total_s'] for r in cold) / len(cold):.1f} s; "
          f"{sum(r['total_s'] > 30 for r in cold)} above 30 s; worst {worst['row']} ({worst['call']})")
    screen = [r for r in rs if r["call"] == "call1_screen"]
    a = [r for r in screen if r["setting"] == "A"]
    a_total, a_call = sum(r["total_s"] for r in a) / len(a), sum(r["call_s"] for r in a) / len(a)
    print(f"\nCall 1 ({a[0]['gpu']}, 2048 state row): A mean compile {a_total:.1f} s, call {a_call:.3f} s")
    for r in screen:
        if r["setting"] != "A":
            print(f"  {r['tag']}: compile {r['total_s'] - a_total:+.1f} s, call {100 * (r['call_s'] / a_call - 1):+.1f}% "
                  f"against A's means; temp {r['temp_mib']:.0f} MiB")


if __name__ == "__main__":
    main()
