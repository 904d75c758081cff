"""A pure ring replay buffer: ``init / add / sample`` over a pytree state.

``add`` scatters a batch of items at ``(insert_pos + i) % capacity``: O(batch) work and, with the
buffer state donated to the jitted step, an in-place update — never a copy of the whole buffer.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    data: Any  # pytree, each leaf [capacity, ...]
    insert_pos: jax.Array  # int32, next slot to write
    size: jax.Array  # int32, number of valid items (<= capacity)

    @property
    def capacity(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[0]


def buffer_init(example_item: Any, capacity: int) -> ReplayBuffer:
    """An empty buffer whose items look like ``example_item`` (no leading axis)."""
    data = jax.tree_util.tree_map(
        lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.asarray(x).dtype), example_item
    )
    return ReplayBuffer(data=data, insert_pos=jnp.zeros((), jnp.int32), size=jnp.zeros((), jnp.int32))


def buffer_add(buffer: ReplayBuffer, items: Any) -> ReplayBuffer:
    """Insert a batch (leading axis n <= capacity); the oldest items are overwritten first."""
    capacity = buffer.capacity
    n = jax.tree_util.tree_leaves(items)[0].shape[0]
    if n > capacity:
        raise ValueError(f"cannot add {n} items to a buffer of capacity {capacity}")
    idx = (buffer.insert_pos + jnp.arange(n, dtype=jnp.int32)) % capacity
    data = jax.tree_util.tree_map(lambda d, x: d.at[idx].set(x.astype(d.dtype)), buffer.data, items)
    return ReplayBuffer(
        data=data,
        insert_pos=(buffer.insert_pos + n) % capacity,
        size=jnp.minimum(buffer.size + n, capacity),
    )


def buffer_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """``batch_size`` items drawn uniformly (with replacement) from the valid part."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree_util.tree_map(lambda d: d[idx], buffer.data)
