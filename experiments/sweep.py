"""Train several variants of a config one after another and compare their curves.

    python -m experiments.sweep --out runs/sweep --base nav2d \
        --variant k30 '{}' --variant k64 '{"num_skills": 64}' --variant const '{"theta_reward": "constant"}'

Each variant is the env preset with the given overrides (dotted keys reach nested configs, e.g.
``{"sac.lr": 3e-4}``). Writes ``<out>/<variant>/`` run directories, ``<out>/sweep.json`` (final
figures) and ``<out>/sweep.png`` (eval distance against env steps).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from gpim_jax.config import ConfigError, json_object, merge_overrides, preset, with_overrides


def undotted(overrides: dict) -> dict:
    """Dotted keys as nested dicts: ``{"sac.lr": 3e-4}`` -> ``{"sac": {"lr": 3e-4}}`` (merged with a
    ``"sac"`` dict given too), the form :func:`gpim_jax.config.with_overrides` takes."""
    out: dict = {}
    for k, v in overrides.items():
        outer, _, inner = k.partition(".")
        out = merge_overrides(out, {outer: {inner: v}} if inner else {k: v})
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--base", default="nav2d", help="env preset to start from")
    ap.add_argument("--variant", nargs=2, action="append", metavar=("NAME", "JSON"), required=True)
    ap.add_argument("--common", default="{}", help="overrides applied to every variant (JSON)")
    ap.add_argument("--goals", default=None, help=".npy goal states to evaluate every variant on")
    args = ap.parse_args(argv)

    from gpim_jax.train import train

    try:  # every variant is checked before the first one trains
        common = undotted(json_object(args.common, "--common"))
        configs = {}
        for name, js in args.variant:
            overrides = merge_overrides(common, undotted(json_object(js, f"--variant {name}")))
            configs[name] = (overrides, with_overrides(preset(args.base), overrides))
    except ConfigError as e:
        ap.error(str(e))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, (overrides, cfg) in configs.items():
        t0 = time.time()
        summary = train(cfg, out / name, log=lambda s, n=name: print(f"{n}: {s}", flush=True))
        summary["total_wall_s"] = round(time.time() - t0, 1)
        summary["overrides"] = overrides
        if args.goals:
            from gpim_jax.api import evaluate_goal_file

            ev = evaluate_goal_file(out / name, args.goals)
            summary["goal_file"] = args.goals
            summary["goal_file_mean_normalized_distance"] = ev["mean_normalized_distance"]
        results[name] = summary
        print(f"== {name}: {json.dumps(summary)}", flush=True)
        (out / "sweep.json").write_text(json.dumps(results, indent=2))
    plot(out, list(results))


def plot(out: Path, names) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name in names:
        rows = [json.loads(l) for l in (out / name / "history.jsonl").read_text().splitlines() if l.strip()]
        ev = [r for r in rows if "eval_distance" in r]
        ax.plot([r["env_steps"] for r in ev], [r["eval_distance"] for r in ev], label=name)
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("normalised final distance, 50 uniform goals")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "sweep.png", dpi=120)


if __name__ == "__main__":
    main()
