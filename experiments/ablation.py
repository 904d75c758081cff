"""Disentanglement ablation on 2D navigation with image goals (the paper's Appendix A.3, Fig. 12).

Variants of the β-VAE goal encoder: ``full`` (α = 1, β = 1, Q-loss gradient into E),
``wo_rec`` (α = 0), ``wo_kl`` (β = 0), ``wo_pol`` (no Q-loss gradient into E). Each variant
trains ``--seeds`` seeds vmapped inside one jitted, scanned call; every ``--eval-every`` train
steps all seeds are evaluated on the same 50 uniform goals (metric I, π_θ deterministic).

Writes to ``--out``: ``ablation.json`` (per variant and seed: the distance curve against env
steps and the final distance; mean ± 95% CI over seeds), ``ablation.md`` (the table),
``ablation_curve.png`` (distance against env steps, mean ± CI band) and ``latent_circle.png``
(E's posterior mean z of goals placed counter-clockwise on a circle, red → green, per variant).

    python -m experiments.ablation --out runs/ablation               # paper-size (GPU)
    python -m experiments.ablation --out runs/abl_smoke --smoke      # a few steps, CPU
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from envs import env_from_config
from gpim_jax.config import ConfigError, EncoderConfig, GPIMConfig, json_object, with_overrides
from gpim_jax.evaluate import make_evaluate
from gpim_jax.train_step import GPIM

VARIANTS = {
    "full": dict(vae_alpha=1.0, vae_beta=1.0, vae_policy_grad=True),
    "wo_rec": dict(vae_alpha=0.0, vae_beta=1.0, vae_policy_grad=True),
    "wo_kl": dict(vae_alpha=1.0, vae_beta=0.0, vae_policy_grad=True),
    "wo_pol": dict(vae_alpha=1.0, vae_beta=1.0, vae_policy_grad=False),
}
# Student t quantile, two-sided 95%, keyed by the number of samples n (df = n − 1); beyond the
# table the normal 1.96
T_975 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}


def ci95(x) -> float:
    x = np.asarray(x, float)
    n = len(x)
    if n < 2:
        return float("nan")
    return float(T_975.get(n, 1.96) * x.std(ddof=1) / math.sqrt(n))


def circle_goals(n: int = 16, centre=(5.0, 5.0), radius: float = 3.5) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], -1).astype(np.float32)


def run_variant(name: str, base: GPIMConfig, seeds: int, eval_every: int, log, budget_s: float = 0.0) -> dict:
    cfg = dataclasses.replace(base, encoder=dataclasses.replace(base.encoder, kind="vae", **VARIANTS[name]))
    gpim = GPIM(cfg, env_from_config(cfg))
    T = gpim.T
    per_step = cfg.env_steps_per_train_step(T)
    n_calls = math.ceil(cfg.total_env_steps / (per_step * eval_every))

    keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(seeds) + cfg.seed)
    state = jax.jit(jax.vmap(gpim.init))(keys)

    def scan_steps(s):
        s, m = jax.lax.scan(lambda c, _: gpim.train_step(c), s, None, length=eval_every)
        return s, jax.tree_util.tree_map(lambda x: x.mean(0), m)

    call = jax.jit(jax.vmap(scan_steps), donate_argnums=0)
    evaluate = make_evaluate(gpim)
    goals = gpim.env.sample_goal_views(jax.random.PRNGKey(10_000), 50)
    eval_all = jax.jit(jax.vmap(lambda s, k: evaluate(s, goals, k)["final"].mean(), in_axes=(0, None)))

    curve, steps = [], []
    t0 = time.time()
    t_compile = None
    for i in range(n_calls):
        state, m = call(state)
        d = np.asarray(eval_all(state, jax.random.PRNGKey(i)))
        if t_compile is None:
            t_compile = time.time() - t0
        curve.append(d.tolist())
        steps.append(int(np.asarray(state.env_steps)[0]))
        log(f"{name}: env steps {steps[-1]:>8d}  distance {np.round(d, 3).tolist()}  "
            f"Δr {np.round(np.asarray(m['delta_r']), 3).tolist()}  "
            f"recon {float(np.mean(m['theta/vae_recon'])):.3g} kl {float(np.mean(m['theta/vae_kl'])):.3g}  "
            f"[{time.time() - t0:.0f}s]")
        if budget_s and time.time() - t0 > budget_s and i + 1 < n_calls:
            log(f"{name}: wall budget {budget_s:.0f}s spent; stopping at {steps[-1]} of {cfg.total_env_steps} env steps")
            break
    wall = time.time() - t0

    # latent z of goals on a circle (seed 0)
    circle = circle_goals()
    params0 = jax.tree_util.tree_map(lambda x: x[0], state.theta.params["encoder"])
    images = gpim.render(jnp.asarray(circle))
    z = np.asarray(gpim.theta_sac.encoder.apply(params0, images, method="encode")[0])
    final = np.asarray(curve[-1])
    return {
        "variant": name,
        "encoder": dataclasses.asdict(cfg.encoder),
        "env_steps": steps,
        "distance": curve,  # [evals][seeds]
        "final_per_seed": final.tolist(),
        "final_mean": float(final.mean()),
        "final_ci95": ci95(final),
        "wall_s": round(wall, 1),
        "first_call_s": round(t_compile, 1),
        "latent_circle": z.tolist(),
    }


def plot(results: list, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for r in results:
        d = np.asarray(r["distance"])
        mean = d.mean(1)
        ci = np.array([ci95(row) for row in d])
        x = np.asarray(r["env_steps"])
        ax.plot(x, mean, label=r["variant"])
        if np.all(np.isfinite(ci)):
            ax.fill_between(x, mean - ci, mean + ci, alpha=0.2)
    ax.set_xlabel("env steps (both policies)")
    ax.set_ylabel("normalized distance to goal (50 goals)")
    ax.set_title("nav2d image goals: disentanglement ablation")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "ablation_curve.png", dpi=120)
    plt.close(fig)

    circle = circle_goals()
    n = len(circle)
    colours = [(1.0 - i / (n - 1), i / (n - 1), 0.0) for i in range(n)]  # red -> green
    fig, axes = plt.subplots(1, len(results) + 1, figsize=(3.2 * (len(results) + 1), 3.2))
    axes[0].scatter(circle[:, 0], circle[:, 1], c=colours)
    axes[0].set_xlim(0, 10), axes[0].set_ylim(0, 10), axes[0].set_aspect("equal")
    axes[0].set_title("goals (counter-clockwise)")
    for ax, r in zip(axes[1:], results):
        z = np.asarray(r["latent_circle"])
        if z.shape[1] == 1:
            z = np.concatenate([z, np.zeros_like(z)], 1)
        ax.scatter(z[:, 0], z[:, 1], c=colours)
        ax.plot(np.r_[z[:, 0], z[:1, 0]], np.r_[z[:, 1], z[:1, 1]], "k-", lw=0.5, alpha=0.4)
        ax.set_title(f"{r['variant']}: z (seed 0)")
        ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    fig.savefig(out / "latent_circle.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--eval-every", type=int, default=10, help="train steps between evaluations")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--overrides", default="{}", help="JSON overrides of the nav2d config")
    p.add_argument("--budget-s", type=float, default=0.0,
                   help="per-variant wall-clock budget; a variant that spends it stops early (its env steps say where)")
    p.add_argument("--smoke", action="store_true", help="a tiny CPU run of the whole script")
    p.add_argument("--replot", action="store_true", help="only rewrite the table and plots from --out's JSON")
    args = p.parse_args(argv)
    if args.replot:
        saved = json.loads((Path(args.out) / "ablation.json").read_text())
        write_report(saved["results"], Path(args.out), saved["config"]["total_env_steps"], saved["seeds"],
                     saved["device"])
        return
    base = GPIMConfig(env="nav2d")
    if args.smoke:
        base = with_overrides(base, {"num_envs": 8, "updates_per_step": 4, "buffer_size": 2000,
                                     "total_env_steps": 2 * 8 * 20 * 4, "sac": {"batch_size": 32, "hidden": 32}})
        args.eval_every = 2
    try:
        base = with_overrides(base, json_object(args.overrides, "--overrides"))
    except ConfigError as e:
        p.error(str(e))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"error: unknown variant(s) {unknown}; choose from {list(VARIANTS)}")

    results = []
    for name in names:
        results.append(run_variant(name, base, args.seeds, args.eval_every, lambda s: print(s, flush=True),
                                   args.budget_s))
        (out / "ablation.json").write_text(json.dumps(
            {"device": str(jax.devices()[0].device_kind), "config": json.loads(base.to_json()),
             "seeds": args.seeds, "results": results}, indent=1))
    write_report(results, out, base.total_env_steps, args.seeds, str(jax.devices()[0].device_kind))


def write_report(results: list, out: Path, total_env_steps: int, seeds: int, device: str) -> None:
    rows = [f"| variant | final distance (mean ± 95% CI, {seeds} seeds) | per seed | wall s |",
            "|---|---|---|---|"]
    for r in results:
        rows.append(f"| {r['variant']} | {r['final_mean']:.3f} ± {r['final_ci95']:.3f} | "
                    f"{', '.join(f'{x:.3f}' for x in r['final_per_seed'])} | {r['wall_s']} |")
    table = "\n".join(rows)
    (out / "ablation.md").write_text(
        f"nav2d, 50×50×3 image goals, {total_env_steps} env steps, device {device}\n\n"
        + table + "\n")
    print(table)
    plot(results, out)


if __name__ == "__main__":
    main()
