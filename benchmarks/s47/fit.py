"""Session 47: the update's cost with and without metrics_every 64, from calls 1-2 (one H100).

    python benchmarks/s47/fit.py

Fits each row's steady train call at N = 1024 and 2048 (benchmarks/s47/call2, call1) as R + U·u
(U = updates per call per policy) and prints u, R, and the pair's change in call and in u."""

import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = {1024: "call2/p1_metrics64_1024.json", 2048: "call1/p1_metrics64_2048.json"}
fit = {}
for mode in ("state", "state_metrics64"):
    (c1, u1), (c2, u2) = [(r["steady_call_s"], r["updates_per_step"]) for r in
                          (json.load(open(os.path.join(HERE, f)))["rows"][f"gpim_{mode}/{n}"] for n, f in FILES.items())]
    u = (c2 - c1) / (u2 - u1)
    fit[mode] = u
    print(f"gpim_{mode}: u = {u * 1e6:.1f} us per update, R = {c1 - u1 * u:.3f} s; calls {c1:.3f} / {c2:.3f} s")
print(f"metrics64 against default: u {fit['state_metrics64'] / fit['state'] - 1:+.1%}")
