"""Session 60's GPU rows as one markdown table: ``python benchmarks/s60/summarize.py``.

Reads each call's row JSON (``callN/TAG.json``, benchmarks.gpu) and the CPU probes of its
``stdout.txt``. Settings (the split call's rollout program's own XLA options): D the session-59
GPU default (none), Ra0 ``xla_gpu_autotune_level`` 0, Rtg ``xla_gpu_enable_triton_gemm`` off, A
both (the new default), AL2 A plus the learn program's GEMM autotuner at 2 candidates."""

import json
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MACHINE = {"call1": "H100 a", "call2": "H200", "call3": "H100 b"}  # call 4's row is in call3/ (same machine)


def probes(call: Path) -> dict:
    text = (call / "stdout.txt").read_text()
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"^(\S+) rc=\d+ .*?cpu probe ([0-9.]+) s", text, re.M)}


def rows():
    for call in sorted(HERE.glob("call*")):
        pr = probes(call)
        for js in sorted(call.glob("*.json"), key=lambda p: p.stat().st_mtime):
            r = json.loads(js.read_text())
            for i, (name, g) in enumerate(r["rows"].items()):
                if g.get("kind") != "gpim" or not g.get("ok"):
                    continue
                st = g.get("split_timings") or {}
                yield {"call": call.name, "tag": js.stem, "row": name, "probe": pr.get(js.stem),
                       "opts": json.dumps(g.get("rollout_options") or {}), "lower": g["lower_s"],
                       "total": g["compile_total_s"], "roll": st.get("rollout_xla_s"), "learn": st.get("learn_xla_s"),
                       "call_s": g["steady_call_s"], "sps": g["env_steps_per_s"], "cold": i == 0,
                       "machine": MACHINE[call.name]}


def f(x, spec=".1f"):
    return "—" if x is None else format(x, spec)


def main() -> None:
    print("| GPU | tag | row | cold | CPU probe s | rollout options | lower s | compile s | rollout XLA s | learn XLA s | steady call s | env steps/s |")
    print("|---|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows():
        print(f"| {r['machine']} | {r['tag']} | {r['row']} | {'yes' if r['cold'] else 'no'} | {f(r['probe'], '.3f')} | "
              f"`{r['opts']}` | {f(r['lower'])} | **{f(r['total'])}** | {f(r['roll'])} | {f(r['learn'])} | "
              f"{f(r['call_s'], '.3f')} | {f(r['sps'], ',.0f')} |")


if __name__ == "__main__":
    sys.exit(main())
