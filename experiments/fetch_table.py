"""Mean ± 95% CI over seeds of ``experiments.fetch``'s results (issue 4, item 3).

    python -m experiments.fetch_table RUN_OR_JSON [RUN_OR_JSON ...]

Each argument is a run directory holding ``fetch_curves.json`` (written by ``python -m
experiments.fetch --run-dir RUN``) or such a JSON file; give one per seed of one setting. Prints,
per scale and curve, π_θ's metric II as mean ± the 95% Student-t half-width over the runs, beside
the references (random actions, a still gripper, the hand-made tracker: the same in every run,
since all start at s_0), and π_θ's goal sensitivity (x, y, z gain diagonal) per run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats

SCALES = (("workspace", "curves"), ("skill", "curves_skill_scale"))


def load(path: str) -> dict:
    p = Path(path)
    p = p / "fetch_curves.json" if p.is_dir() else p
    if not p.is_file():
        raise SystemExit(f"no fetch_curves.json at {path} (run python -m experiments.fetch --run-dir RUN first)")
    return json.loads(p.read_text())


def mean_ci(values) -> tuple[float, float]:
    """Mean and the 95% Student-t half-width (0 for one value)."""
    v = np.asarray(values, float)
    if v.size < 2:
        return float(v.mean()), 0.0
    return float(v.mean()), float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))


def table(results: list[dict]) -> dict:
    out = {"runs": [r["run_dir"] for r in results], "n": len(results)}
    for scale, key in SCALES:
        for name in results[0][key]:
            rows = [r[key][name] for r in results]
            m, h = mean_ci([c["gpim_metric_II"] for c in rows])
            ref = {k: next((c[k] for c in rows if k in c), None)  # older JSONs lack the tracker
                   for k in ("random_metric_II", "still_metric_II", "tracker_metric_II")}
            out[f"{scale}/{name}"] = {"gpim_mean": round(m, 4), "gpim_ci95": round(h, 4),
                                      "gpim_per_run": [round(c["gpim_metric_II"], 4) for c in rows],
                                      **{k: None if v is None else round(v, 4) for k, v in ref.items()}}
    out["gain_diagonal_per_run"] = [None if "theta_goal_sensitivity" not in r else
                                    [round(r["theta_goal_sensitivity"]["gain"][i][i], 3) for i in range(3)]
                                    for r in results]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    args = ap.parse_args(argv)
    t = table([load(r) for r in args.runs])
    print(f"{t['n']} runs: {', '.join(t['runs'])}")
    print(f"{'scale/curve':18s} {'π_θ mean ± 95% CI':>20s} {'per run':>26s} {'random':>7s} {'still':>7s} {'tracker':>8s}")
    for k, v in t.items():
        if "/" in k:
            per = " ".join(f"{x:.3f}" for x in v["gpim_per_run"])
            tr = "—" if v["tracker_metric_II"] is None else f"{v['tracker_metric_II']:.4f}"
            print(f"{k:18s} {v['gpim_mean']:>11.3f} ± {v['gpim_ci95']:.3f} {per:>26s} "
                  f"{v['random_metric_II']:>7.3f} {v['still_metric_II']:>7.3f} {tr:>8s}")
    print("π_θ's gain diagonal (x, y, z) per run:", t["gain_diagonal_per_run"])
    print(json.dumps(t))


if __name__ == "__main__":
    main()
