"""Under ``vmap``, JAX's ``rbg`` and ``unsafe_rbg`` PRNGs draw every batch member's bits from the
first member's key (JAX's batching rule for ``rng_bit_generator``); threefry draws each member's
from its own key. Runs on a CPU:

    python benchmarks/s57/rbg_vmap_check.py
"""

import jax
import jax.numpy as jnp

if __name__ == "__main__":
    for impl in ("threefry2x32", "rbg", "unsafe_rbg"):
        k = jax.random.split(jax.random.key(0, impl=impl), 3)
        draw = jax.jit(jax.vmap(lambda key: jax.random.normal(key, (2,))))
        a, b = draw(k[:2]), draw(jnp.stack([k[0], k[2]]))  # member 1's key changed, member 0's not
        print(f"{impl}: member 1's draw follows its own key: {bool((a[1] != b[1]).any())}; "
              f"member 0's unchanged: {bool((a[0] == b[0]).all())}")
