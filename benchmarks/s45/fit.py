"""Session 45: what bounds P1 at large N, from host 2's three processes (benchmarks/s45/call3-5).

    python benchmarks/s45/fit.py

Fits GPIM's steady train call as R + U·u (U = updates per call per policy; R the rollout) and
brax SAC's env step (N envs, then N/2 updates) as E + (N/2)·v, by least squares over N = 128,
1024, 2048, and prints the P1 the two fits give per N, its limit 2v/u, and the u P1 = 1.5 needs at
2048 (at this R)."""

import json
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = {128: "call3/p128.json", 1024: "call5/p1_wfirst_1024.json", 2048: "call4/p2048.json"}
T = 50  # halfcheetah's episode length: 2·N·T env steps per GPIM call

ns, calls, updates, brax = [], [], [], []
for n, f in FILES.items():
    rows = json.load(open(os.path.join(HERE, f)))["rows"]
    g, b = rows[f"gpim_state/{n}"], rows[f"brax_sac/{n}"]
    ns.append(n), calls.append(g["steady_call_s"]), updates.append(g["updates_per_step"])
    brax.append(b["env_steps_per_s"])
ns, calls, updates, brax = map(np.asarray, (ns, calls, updates, brax))
(R, u), *_ = np.linalg.lstsq(np.c_[np.ones(3), updates], calls, rcond=None)
step = ns / brax  # seconds per brax env step
(E, v), *_ = np.linalg.lstsq(np.c_[np.ones(3), ns / 2], step, rcond=None)
print(f"GPIM call = {R:.3f} s + U x {u * 1e6:.1f} us  (residuals ms: {np.round((calls - R - updates * u) * 1e3, 1)})")
print(f"brax step = {E * 1e3:.1f} ms + (N/2) x {v * 1e6:.1f} us  (residuals ms: {np.round((step - E - ns / 2 * v) * 1e3, 1)})")
for n in (128, 1024, 2048, 4096):
    gpim = 2 * n * T / (R + n * T / 2 * u)
    print(f"N = {n}: P1 from the fits {gpim / (n / (E + n / 2 * v)):.3f}")
print(f"limit 2v/u = {2 * v / u:.3f}")
need = 2 * 2048 * T / (1.5 * brax[ns == 2048][0])
print(f"P1 = 1.5 at 2048 needs a call <= {need:.3f} s, u <= {(need - R) / (2048 * T / 2) * 1e6:.1f} us")
