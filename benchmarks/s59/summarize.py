"""Session 59's GPU rows as one markdown table: ``python benchmarks/s59/summarize.py``.

Reads each call's row JSON (``callN/TAG.json``, benchmarks.gpu) and the CPU probes of its
``stdout.txt``. Settings: M the one-program train call, S the split call (learn compiled on
the second thread), S2 the split call compiling the rollout on the second thread (the committed
order), F the fusion autotuner off, flat the flat lockstep layout."""

import json
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MACHINE = {"call1": "H200 a", "call2": "H200 b", "call3": "H200 b", "call4": "H200 b"}  # calls 3-4 found b warm


def probes(call: Path) -> dict:
    f = call / "stdout.txt"
    text = f.read_text() if f.exists() else ""
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"^(\S+) rc=\d+ .*?cpu probe ([0-9.]+) s", text, re.M)}


def rows():
    for call in sorted(HERE.glob("call*"), key=lambda p: int(p.name[4:])):
        pr = probes(call)
        for js in sorted(call.glob("*.json"), key=lambda p: int(p.stem.split("_")[0]) if p.stem[0].isdigit() else 0):
            r = json.loads(js.read_text())
            for name, g in r["rows"].items():
                if g.get("kind") != "gpim" or not g.get("ok"):
                    continue
                st = g.get("split_timings") or {}
                yield {"call": call.name, "tag": js.stem, "row": name, "probe": pr.get(js.stem),
                       "lower": g["lower_s"], "xla": g["compile_s"], "total": g["compile_total_s"],
                       "roll": st.get("rollout_xla_s"), "learn": st.get("learn_xla_s"),
                       "call_s": g["steady_call_s"], "sps": g["env_steps_per_s"],
                       "cold": list(r["rows"]).index(name) == 0, "machine": MACHINE[call.name]}


def f(x, spec=".1f"):
    return "—" if x is None else format(x, spec)


def main() -> None:
    print("| call | GPU | tag | row | cold | CPU probe s | lower s | then XLA s | compile s | rollout XLA s | learn XLA s | steady call s | env steps/s |")
    print("|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows():
        print(f"| {r['call']} | {r['machine']} | {r['tag']} | {r['row']} | {'yes' if r['cold'] else 'no'} | {f(r['probe'], '.3f')} | "
              f"{f(r['lower'])} | {f(r['xla'])} | **{f(r['total'])}** | {f(r['roll'])} | {f(r['learn'])} | "
              f"{f(r['call_s'], '.3f')} | {f(r['sps'], ',.0f')} |")


if __name__ == "__main__":
    sys.exit(main())
