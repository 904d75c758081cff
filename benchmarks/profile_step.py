"""Issue 5: where one GPIM train call's GPU time goes, from a ``jax.profiler`` trace.

``python -m benchmarks.profile_step --envs 1024 --out DIR``

Builds ``benchmarks.gpu``'s state-goal train call (halfcheetah, batch 512, hidden 256×2, UTD 0.5
per policy unless ``--updates``), compiles it, runs one warm-up call, then traces
``--calls`` calls with ``jax.profiler.trace`` and summarises the device events of the
``*.xplane.pb`` it writes, read with ``jax.profiler.ProfileData``. Host and Python tracers are
off and there is no JSON conversion: with both on, a tiny CPU run's one traced call took 20.6 s
and writing its trace 18–27 s (session 39). The summary: the device events' count and summed
duration per op name (top ``--top``), the device
busy time against the wall time of the traced calls, and the events per update step. Writes
``DIR/profile.json`` and prints a table. The raw trace (large) stays in ``--trace-dir``. Each
phase prints its time as it ends, so a run cut by a timeout shows how far it got.

``python -m benchmarks.profile_step --diff FEWER/profile.json MORE/profile.json``: no run; from two
profiles of the same call with fewer and more ``--updates``, the device events and busy time one
update adds (per op name too) and the busy time of the rest of one call.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import time

import jax
import numpy as np


def summarise_events(events, device_processes, top: int, lines=None) -> dict:
    """``events``: ``(name, start_us, dur_us)`` of device events -> their count and summed
    duration per op name (top ``top``), and the device busy time (the union of their intervals)."""
    per = collections.defaultdict(lambda: [0, 0.0])
    spans = []
    for name, ts, dur in events:
        per[name][0] += 1
        per[name][1] += dur
        spans.append((ts, ts + dur))
    busy, last = 0.0, -np.inf  # union of the device events' intervals
    for a, b in sorted(spans):
        if b <= last:
            continue
        busy += b - max(a, last)
        last = b
    rows = sorted(per.items(), key=lambda kv: -kv[1][1])
    out = {
        "device_processes": sorted(device_processes),
        "events": int(sum(c for c, _ in per.values())), "summed_event_us": float(sum(d for _, d in per.values())),
        "busy_us": busy,
        "top": [{"name": n, "count": c, "total_us": d, "mean_us": d / c} for n, (c, d) in rows[:top]],
    }
    if lines is not None:
        out["lines"] = lines
    return out


def summarise_xspace(path: str, top: int) -> dict:
    """Device events of an ``*.xplane.pb`` (what ``jax.profiler.trace`` writes, read with
    ``jax.profiler.ProfileData``: no JSON conversion). On a device plane with CUDA stream lines
    (``Stream #…``) only those count: the kernels; other lines are listed in ``lines``."""
    from jax.profiler import ProfileData

    events, planes, lines = [], [], {}
    for plane in ProfileData.from_file(path).planes:
        if not plane.name.startswith("/device:"):
            continue
        planes.append(plane.name)
        plane_lines = list(plane.lines)
        streams = [ln for ln in plane_lines if ln.name.startswith("Stream")]
        for ln in plane_lines:
            evs = list(ln.events)
            lines[f"{plane.name} {ln.name}"] = len(evs)
            if streams and not ln.name.startswith("Stream"):
                continue
            events += [(e.name, e.start_ns / 1e3, e.duration_ns / 1e3) for e in evs]
    return {"trace_file": path, **summarise_events(events, planes, top, lines)}


def summarise(trace_dir: str, top: int) -> dict:
    """The newest ``*.xplane.pb`` under ``trace_dir``, summarised (:func:`summarise_xspace`)."""
    files = sorted(glob.glob(os.path.join(trace_dir, "**", "*.xplane.pb"), recursive=True), key=os.path.getmtime)
    if not files:
        return {"error": f"no *.xplane.pb under {trace_dir}"}
    return summarise_xspace(files[-1], top)


def per_update(small: dict, large: dict) -> dict:
    """Two ``profile.json`` of the same train call (same N) with fewer and more updates per step:
    what one update adds (device events, busy µs; per op name, for the ops in both tops) and the
    device time of the rest of one call (its rollout etc.): busy − updates × busy per update."""
    for k in ("n", "calls"):
        if small.get(k) != large.get(k):
            raise ValueError(f"the two profiles differ in {k}: {small.get(k)} against {large.get(k)}")
    calls = small["calls"]
    du = (large["updates_per_step"] - small["updates_per_step"]) * calls
    if du <= 0:
        raise ValueError("the second profile must have more updates per step than the first")
    top_small = {r["name"]: r for r in small["top"]}
    ops = [{"name": r["name"], "count": (r["count"] - top_small[r["name"]]["count"]) / du,
            "us": (r["total_us"] - top_small[r["name"]]["total_us"]) / du}
           for r in large["top"] if r["name"] in top_small]
    busy = (large["busy_us"] - small["busy_us"]) / du
    return {"updates": [small["updates_per_step"], large["updates_per_step"]], "n": small["n"],
            "events_per_update": (large["events"] - small["events"]) / du, "busy_us_per_update": busy,
            "rest_busy_s_per_call": (small["busy_us"] / calls - small["updates_per_step"] * busy) / 1e6,
            "ops": sorted(ops, key=lambda o: -o["us"])}


def _print_diff(paths, top):
    small, large = (json.load(open(p)) for p in paths)
    d = per_update(small, large)
    print(f"N={d['n']}, updates {d['updates'][0]} -> {d['updates'][1]}: {d['events_per_update']:.1f} device events "
          f"and {d['busy_us_per_update']:.1f} µs busy per update; the rest of one call: "
          f"{d['rest_busy_s_per_call']:.3f} s busy")
    print("| op (in both tops) | per update | µs per update |\n|---|---:|---:|")
    for o in d["ops"][:top]:
        print(f"| {o['name'][:70]} | {o['count']:.2f} | {o['us']:.2f} |")
    return d


def main(argv=None):
    from benchmarks.step_variants import make_gpim
    from gpim_jax.train_step import init_state, make_train_call

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--updates", type=int, default=0, help="updates_per_step (0: UTD 0.5 per policy)")
    p.add_argument("--calls", type=int, default=1)
    p.add_argument("--top", type=int, default=40)
    p.add_argument("--small", action="store_true")
    p.add_argument("--out", default="profile_step", help="folder of profile.json")
    p.add_argument("--trace-dir", default="/tmp/gpim_profile_trace", help="where the raw trace goes (large)")
    p.add_argument("--diff", nargs=2, metavar=("FEWER.json", "MORE.json"),
                   help="no run: per-update figures from two profile.json with fewer and more --updates")
    a = p.parse_args(argv)
    if a.diff:
        return _print_diff(a.diff, a.top)
    t0 = time.perf_counter()

    def progress(what):  # flushed at once: a run cut by a timeout still shows how far it got
        print(f"[profile] {what} (t = {time.perf_counter() - t0:.1f} s)", flush=True)

    overrides = {"updates_per_step": a.updates} if a.updates else None
    g, config, env = make_gpim(a.envs, overrides=overrides, small=a.small)
    state = init_state(config, env)
    progress(f"built: N = {a.envs}, {config.updates_per_step} updates per step")
    call = make_train_call(config, env, num_steps=1).lower(state).compile()
    progress("compiled")
    state, m = call(state)
    jax.block_until_ready((state, m))
    progress("warm-up call done")
    os.makedirs(a.out, exist_ok=True)
    tdir = a.trace_dir
    t = time.perf_counter()
    opts = jax.profiler.ProfileOptions()
    opts.host_tracer_level, opts.python_tracer_level = 0, 0  # device events only: a smaller trace, written sooner
    with jax.profiler.trace(tdir, profiler_options=opts):  # no perfetto JSON: summarised from the xplane
        for _ in range(a.calls):
            state, m = call(state)
        jax.block_until_ready((state, m))
        progress(f"{a.calls} traced call(s) done; writing the trace")
    wall = time.perf_counter() - t
    progress("trace written")
    s = summarise(tdir, a.top)
    progress("trace summarised")
    s.update({"n": a.envs, "updates_per_step": config.updates_per_step, "calls": a.calls, "wall_s": wall,
              "device_kind": jax.devices()[0].device_kind, "jax": jax.__version__,
              "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")})
    if "events" in s:
        u = config.updates_per_step * a.calls
        s["events_per_update"] = s["events"] / max(u, 1)
        print(f"N={a.envs} updates/step {config.updates_per_step}: wall {wall:.3f} s, device busy "
              f"{s['busy_us'] / 1e6:.3f} s, {s['events']} device events ({s['events_per_update']:.1f} per update)")
        print("| op | count | total ms | mean µs |\n|---|---:|---:|---:|")
        for r in s["top"]:
            print(f"| {r['name'][:70]} | {r['count']} | {r['total_us'] / 1e3:.1f} | {r['mean_us']:.1f} |")
    else:
        print(s)
    with open(os.path.join(a.out, "profile.json"), "w") as f:
        json.dump(s, f, indent=1)
    return s


if __name__ == "__main__":
    main()
