"""Issue 5: what the compiled GPIM train call launches per loop trip, read from XLA's optimized HLO.

``python -m benchmarks.hlo_census --envs 1024 --updates 2560 --out X.json [--hlo-out H.txt.gz] [--list]``
(``--hlo-in H.txt.gz``: no compile, read a saved module; ``--list``: every op of the update loop;
``--chain``: its longest dependent chain)

A device profile (``benchmarks.profile_step``) names kernels but not the code that made them; the
optimized HLO does. This compiles ``benchmarks.gpu``'s state-goal train call, takes
``compiled.as_text()`` and, for every ``while`` loop (``lax.scan``/``fori_loop``), counts the
top-level instructions of its body that run as something (fusions, copies, library calls, nested
loops; parameters, tuples, bitcasts and constants cost nothing) and lists the copies and pure
slice fusions (on a GPU, contiguous ones run as device-to-device memcpys) with their shapes and
the innermost line of our code they come from, and the longest chain of them that depend on each
other (``depth``: what bounds a trip where independent kernels overlap; ``--chain`` prints it).
The loop with ``updates_per_step / update_unroll`` trips is the SAC/q_φ update loop: its body
count is the kernels per update.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import os
import re
import time

FREE = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant", "after-all", "partition-id",
        "replica-id", "opt-barrier"}
SLICE_ONLY = {"parameter", "slice", "dynamic-slice", "bitcast", "constant", "reshape", "copy", "transpose"}
_COMP = re.compile(r"^(ENTRY )?%?([\w.\-]+) \(.*\{$")
_INSTR = re.compile(r"^\s*(ROOT )?%?([\w.\-]+) = (.+?) ([\w\-]+)\((.*)$")


def parse_hlo(text: str) -> dict:
    """Computations of an HLO module text: name -> list of (name, shape, opcode, rest of line),
    plus the stack-frame tables (id -> (file, function, line))."""
    comps, cur, entry = {}, None, None
    files, funcs, locs, frames = {}, {}, {}, {}
    section = None
    for line in text.splitlines():
        if line in ("FileNames", "FunctionNames", "FileLocations", "StackFrames"):
            section = line
            continue
        if section and line and not line.startswith("%") and not line.startswith("ENTRY"):
            m = re.match(r"^(\d+) (.*)$", line)
            if m:
                i, v = int(m.group(1)), m.group(2)
                if section == "FileNames":
                    files[i] = v.strip('"')
                elif section == "FunctionNames":
                    funcs[i] = v.strip('"')
                elif section == "FileLocations":
                    d = dict(re.findall(r"(\w+)=(-?\d+)", v))
                    locs[i] = (int(d.get("file_name_id", 0)), int(d.get("function_name_id", 0)), int(d.get("line", 0)))
                elif section == "StackFrames":
                    d = dict(re.findall(r"(\w+)=(-?\d+)", v))
                    frames[i] = (int(d.get("file_location_id", 0)), int(d.get("parent_frame_id", 0)))
                continue
        m = _COMP.match(line)
        if m:
            section = None
            cur = m.group(2)
            comps[cur] = []
            if m.group(1):
                entry = cur
            continue
        if line.startswith("}"):
            cur = None
            continue
        if cur is not None:
            mi = _INSTR.match(line)
            if mi:
                comps[cur].append((mi.group(2), mi.group(3), mi.group(4), mi.group(5)))
    return {"comps": comps, "entry": entry, "files": files, "funcs": funcs, "locs": locs, "frames": frames}


def frame_chain(mod: dict, frame_id: int, limit: int = 64) -> list:
    """(file, function, line) from the innermost frame outwards."""
    out, seen = [], set()
    while frame_id and frame_id not in seen and len(out) < limit:
        seen.add(frame_id)
        loc_id, parent = mod["frames"].get(frame_id, (0, 0))
        f, fn, ln = mod["locs"].get(loc_id, (0, 0, 0))
        out.append((mod["files"].get(f, "?"), mod["funcs"].get(fn, "?"), ln))
        frame_id = parent
    return out


def source_of(mod: dict, rest: str, ours: str = "gpim_jax") -> str:
    """The innermost frame in a file of ``ours`` (else the innermost frame), as file:line (function)."""
    m = re.search(r"stack_frame_id=(\d+)", rest)
    if m:
        chain = frame_chain(mod, int(m.group(1)))
        for f, fn, ln in chain:
            if ours in f:
                return f"{f.split(ours, 1)[1].lstrip('/')}:{ln} ({fn})"
        if chain:
            f, fn, ln = chain[0]
            return f"{os.path.basename(f)}:{ln} ({fn})"
    m = re.search(r'source_file="([^"]+)" source_line=(\d+)', rest)
    if m:
        return f"{os.path.basename(m.group(1))}:{m.group(2)}"
    m = re.search(r'op_name="([^"]+)"', rest)
    return m.group(1)[-80:] if m else "?"


def _called(rest: str, key: str):
    m = re.search(key + r"=%?([\w.\-]+)", rest)
    return m.group(1) if m else None


def _kind(mod, op, rest) -> str:
    """What one top-level instruction runs as."""
    if op == "fusion":
        kind = (re.search(r"kind=(\w+)", rest) or [None, "?"])[1]
        body = mod["comps"].get(_called(rest, "calls"), [])
        if body and all(i[2] in SLICE_ONLY for i in body) and any(i[2] in ("slice", "dynamic-slice") for i in body):
            return "slice fusion"
        return f"fusion {kind}"
    if op == "custom-call":
        t = re.search(r'custom_call_target="([^"]+)"', rest)
        return f"custom-call {t.group(1) if t else '?'}"
    return op


def census(mod: dict, comp: str, listing: bool = False) -> dict:
    """Top-level instructions of ``comp`` that run as something, by kind, with the copies and
    slice fusions listed (shape, source); with ``listing`` every such instruction, in order."""
    by_kind, moves, every = collections.Counter(), [], []
    for name, shape, op, rest in mod["comps"].get(comp, []):
        if op in FREE:
            continue
        k = _kind(mod, op, rest)
        by_kind[k] += 1
        item = {"kind": k, "name": name, "shape": shape.split("{")[0], "source": source_of(mod, rest)}
        if k in ("copy", "slice fusion", "copy-start", "dynamic-slice", "slice"):
            moves.append(item)
        if listing:
            every.append(item)
    info = {i[0]: i for i in mod["comps"].get(comp, [])}
    chain = [{"kind": _kind(mod, info[n][2], info[n][3]), "name": n, "shape": info[n][1].split("{")[0],
              "source": source_of(mod, info[n][3])} for n in longest_chain(mod, comp)]
    out = {"ops": sum(by_kind.values()), "by_kind": dict(by_kind.most_common()), "moves": moves,
           "depth": len(chain), "chain": chain}
    if listing:
        out["listing"] = every
    return out


def longest_chain(mod: dict, comp: str) -> list:
    """The longest chain of instructions of ``comp`` that run as something, each reading the one
    before it (free instructions pass their inputs' chain on), as instruction names in order.
    Where independent kernels may run at once (command buffers as DAGs, CONCURRENT), one trip
    takes at least ``len(chain)`` kernel latencies."""
    instrs = mod["comps"].get(comp, [])
    names = {i[0] for i in instrs}
    d, prev = {}, {}
    for name, shape, op, rest in instrs:  # HLO text lists each instruction after its operands
        inputs = [n for n in re.findall(r"%([\w.\-]+)", rest) if n in names and n in d]
        best = max(inputs, key=lambda n: d[n], default=None)
        d[name] = (0 if op in FREE else 1) + (d[best] if best else 0)
        prev[name] = best
    if not d:
        return []
    runs = {i[0] for i in instrs if i[2] not in FREE}
    chain, n = [], max(d, key=d.get)
    while n is not None:
        if n in runs:
            chain.append(n)
        n = prev[n]
    return chain[::-1]


def while_loops(mod: dict, listing: bool = False) -> list:
    """Every while instruction: where it is, its trip count (if XLA knows it), its body's census."""
    out = []
    for comp, instrs in mod["comps"].items():
        for name, shape, op, rest in instrs:
            if op != "while":
                continue
            body = _called(rest, "body")
            trip = re.search(r'"known_trip_count":\{"n":"(\d+)"', rest)
            c = census(mod, body, listing)
            out.append({"while": name, "in": comp, "body": body, "trip_count": int(trip.group(1)) if trip else None,
                        "source": source_of(mod, rest), **c})
    return out


def update_loop_trips(config) -> int:
    """Trips of the update loop of ``config``'s train call: its updates per loop (the train step's,
    or ``metrics_every``'s chunk) over the updates per trip (``update_unroll``)."""
    per_loop = config.metrics_every if config.metrics_every > 1 else config.updates_per_step
    return per_loop // config.update_unroll


def summarise(text: str, update_trips: int | None = None, listing: bool = False) -> dict:
    mod = parse_hlo(text)
    loops = while_loops(mod, listing)
    s = {"entry": census(mod, mod["entry"]), "loops": loops}
    if update_trips is not None:
        s["update_loop"] = next((l for l in loops if l["trip_count"] == update_trips), None)
    return s


def main(argv=None):
    from benchmarks.step_variants import make_gpim
    from gpim_jax.train_step import init_state, make_train_call

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--updates", type=int, default=0, help="updates_per_step (0: UTD 0.5 per policy)")
    p.add_argument("--small", action="store_true", help="tiny networks and updates (CPU check)")
    p.add_argument("--override", action="append", default=[], help="config key=value (JSON value)")
    p.add_argument("--moves", type=int, default=40, help="copies / slice fusions of the update loop printed")
    p.add_argument("--out", default="hlo_census.json")
    p.add_argument("--hlo-out", default="", help="also write the optimized HLO text here (.gz)")
    p.add_argument("--hlo-in", default="", help="no compile: read this optimized HLO text (.gz from --hlo-out)")
    p.add_argument("--list", action="store_true", help="print every op of the update loop (kind, shape, source)")
    p.add_argument("--chain", action="store_true", help="print the update loop's longest dependent chain of ops")
    a = p.parse_args(argv)
    import jax

    overrides = {"updates_per_step": a.updates} if a.updates else {}
    for kv in a.override:
        k, v = kv.split("=", 1)
        overrides[k] = json.loads(v)
    g, config, env = make_gpim(a.envs, overrides=overrides or None, small=a.small)
    t = time.perf_counter()
    if a.hlo_in:  # the same --envs / --updates / --override must say what it was compiled from
        with gzip.open(a.hlo_in, "rt") as f:
            text = f.read()
    else:
        text = make_train_call(config, env, num_steps=1).lower(init_state(config, env)).compile().as_text()
    compile_s = None if a.hlo_in else time.perf_counter() - t
    if a.hlo_out:
        with gzip.open(a.hlo_out, "wt") as f:
            f.write(text)
    trips = update_loop_trips(config)
    s = summarise(text, trips, a.list)
    s.update({"n": a.envs, "updates_per_step": config.updates_per_step, "update_unroll": config.update_unroll,
              "overrides": overrides, "compile_s": compile_s, "hlo_in": a.hlo_in or None,
              "device_kind": None if a.hlo_in else jax.devices()[0].device_kind,
              "jax": jax.__version__, "XLA_FLAGS": os.environ.get("XLA_FLAGS", "")})
    with open(a.out, "w") as f:
        json.dump(s, f, indent=1)
    where = f"from {a.hlo_in}" if a.hlo_in else f"{jax.devices()[0].device_kind}, compile {compile_s:.1f} s"
    print(f"N={a.envs} ({where}): {len(s['loops'])} while loops")
    for l in sorted(s["loops"], key=lambda l: -(l["trip_count"] or 0)):
        print(f"  loop {l['while']} trips {l['trip_count']} in {l['in']}: {l['ops']} ops/trip  {l['source']}")
    u = s.get("update_loop")
    if u is None:
        print(f"no loop with {trips} trips (the update loop) found")
        return s
    print(f"update loop ({trips} trips): {u['ops']} ops per trip, {u['depth']} on its longest dependent chain")
    def show(o):
        print(f"  {o['name'][:36]:36s} {o['kind'][:22]:22s} {o['shape'][:36]:36s} {o['source'][:90]}")

    if a.chain:
        print(f"its longest dependent chain ({u['depth']}):")
        for o in u["chain"]:
            show(o)
    for o in u.get("listing", []):
        show(o)
    for k, v in u["by_kind"].items():
        print(f"  {v:5d}  {k}")
    moves = collections.Counter((m["kind"], m["source"]) for m in u["moves"])
    print(f"copies / slice fusions per trip: {len(u['moves'])}, by source:")
    for (k, src), v in moves.most_common(a.moves):
        print(f"  {v:4d}  {k:12s} {src}")
    return s


if __name__ == "__main__":
    main()
