"""Figures written into run directories."""

from __future__ import annotations

import json
from pathlib import Path


def plot_history(history_path: Path, out: Path, title: str = "GPIM") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(line) for line in Path(history_path).read_text().splitlines() if line.strip()]
    ev = [r for r in rows if "eval_distance" in r]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([r["env_steps"] for r in rows], [r["delta_r"] for r in rows], alpha=0.5, label="Δr (training rollouts)")
    if ev:
        ax.plot([r["env_steps"] for r in ev], [r["eval_distance"] for r in ev], marker="o", ms=3,
                label="eval: normalised distance, uniform goals")
        ax.plot([r["env_steps"] for r in ev], [r["delta_r_eval"] for r in ev], marker=".", ms=3,
                label="eval: Δr on π_μ goals (deterministic)")
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("normalised distance to goal")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
