"""What one β-VAE update costs on 50×50×3 colour-shape goals, per batch of 128 (CPU or GPU).

    python -m benchmarks.vae_image_cost

Times the gradient of π_θ's goal features (E's posterior mean) and of Dis_loss (encode + decode),
for the whole batch, for ``encoder.vae_batch`` 32, with ``encoder.foreground`` and with ``encoder.factorised``, as the mean
of 50 jitted calls after one warm-up call. Only ratios from one run on one machine mean much.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

from envs.colour_shape import shape_image
from gpim_jax.networks import VAEGoalEncoder


def _ms(fn, *args, n: int = 50) -> float:
    jax.block_until_ready(fn(*args))
    t0 = time.perf_counter()
    for _ in range(n):
        out = fn(*args)
    jax.block_until_ready(out)
    return (time.perf_counter() - t0) / n * 1e3


def main(batch: int = 128, hidden: int = 64) -> dict:
    images = jax.vmap(shape_image)(jnp.arange(batch) % 4)
    key = jax.random.PRNGKey(1)
    rows = {}
    for name, kw in [("whole batch", {}), ("vae_batch 32", {"loss_batch": 32}),
                     ("vae_batch 32 + foreground", {"loss_batch": 32, "foreground": True}),
                     ("vae_batch 32 + factorised", {"loss_batch": 32, "factorised": True})]:
        enc = VAEGoalEncoder(goal_shape=(50, 50, 3), hidden=hidden, **kw)
        params = enc.init(jax.random.PRNGKey(0), images)
        features = jax.jit(jax.grad(lambda p, g: enc.apply(p, g).sum()))
        dis = jax.jit(jax.grad(lambda p, g: enc.apply(p, g, key, method="loss")[0]))
        rows[name] = {"features_ms": _ms(features, params, images), "dis_loss_ms": _ms(dis, params, images)}
    print(f"device: {jax.devices()[0].device_kind}; batch {batch}, hidden {hidden}")
    print("| encoder | grad of π_θ's goal features, ms | grad of Dis_loss, ms | sum, ms |\n|---|---:|---:|---:|")
    for name, r in rows.items():
        print(f"| {name} | {r['features_ms']:.2f} | {r['dis_loss_ms']:.2f} | {r['features_ms'] + r['dis_loss_ms']:.2f} |")
    return rows


if __name__ == "__main__":
    main()
