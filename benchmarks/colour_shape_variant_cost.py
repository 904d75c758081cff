"""What a colour_shape variant's train call costs against another's, in ONE process (CPU or GPU).

    python -m benchmarks.colour_shape_variant_cost [--variants heldout_code_attend_uniform,heldout_code_attend_heads]
                                                   [--rounds 3] [--calls 2] [--out X.json]

For each variant of ``experiments.colour_shape.VARIANTS`` on the colour_shape preset: the jitted,
state-donating train call (``config.steps_per_call`` train steps, as ``train`` runs it), one
warm-up call (compile time), then ``--rounds`` rounds in which every variant runs ``--calls``
timed calls in turn, so that a change in the machine's load falls on all of them alike. Prints
env steps/s (both policies' steps) per variant, the best round's, and each variant's ratio to
the first. Only ratios from one run on one machine mean much.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

from experiments.colour_shape import VARIANTS
from gpim_jax.config import preset, with_overrides
from gpim_jax.train import build
from gpim_jax.train_step import init_state, make_train_call


def main(variants, rounds: int = 3, calls: int = 2) -> dict:
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}; known: {sorted(VARIANTS)}")
    runs = {}
    for v in variants:
        config = with_overrides(preset("colour_shape"), VARIANTS[v])
        gpim = build(config)
        call = make_train_call(config, gpim.env)
        state = init_state(config, gpim.env)
        t0 = time.perf_counter()
        state, _ = call(state)
        jax.block_until_ready(state)
        per_call = config.env_steps_per_train_step(gpim.T) * config.steps_per_call
        runs[v] = {"call": call, "state": state, "per_call": per_call,
                   "first_call_s": time.perf_counter() - t0, "rates": []}
    for _ in range(rounds):
        for v, r in runs.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                r["state"], _ = r["call"](r["state"])
            jax.block_until_ready(r["state"])
            r["rates"].append(calls * r["per_call"] / (time.perf_counter() - t0))
    base = max(runs[variants[0]]["rates"])
    out = {"device": jax.devices()[0].platform, "rounds": rounds, "calls_per_round": calls,
           "variants": {v: {"env_steps_per_call": r["per_call"], "first_call_s": round(r["first_call_s"], 1),
                            "env_steps_per_s": [round(x) for x in r["rates"]],
                            "best_env_steps_per_s": round(max(r["rates"])),
                            "ratio_to_first": round(max(r["rates"]) / base, 3)} for v, r in runs.items()}}
    print(f"{'variant':45s} {'first call s':>12s} {'best env steps/s':>17s} {'ratio':>6s}")
    for v, r in out["variants"].items():
        print(f"{v:45s} {r['first_call_s']:12.1f} {r['best_env_steps_per_s']:17d} {r['ratio_to_first']:6.3f}")
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", default="heldout_code_attend_uniform,heldout_code_attend_heads")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--calls", type=int, default=2)
    p.add_argument("--out", default=None)
    a = p.parse_args()
    if a.rounds < 1 or a.calls < 1:
        raise SystemExit("--rounds and --calls must be >= 1")
    result = main(a.variants.split(","), a.rounds, a.calls)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)
