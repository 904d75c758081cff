"""A pure ring replay buffer: ``init / add / sample`` over a pytree state (``sample`` is
``take`` of ``indices``).

``add`` scatters a batch of items at ``(insert_pos + i) % capacity``: O(batch) work and, with the
buffer state donated to the jitted step, an in-place update — never a copy of the whole buffer.

Shards. A buffer of ``num_shards`` S > 1 is S contiguous blocks of ``capacity / S`` slots (the data
leaves keep their ``[capacity, ...]`` shape; block s is rows ``s·C … (s+1)·C − 1``, C = capacity / S).
``add`` splits its batch into S contiguous groups and writes group s into block s at the blocks'
common position; ``sample`` draws ``batch / S`` items uniformly within each block and concatenates
them block by block (stratified: uniform over the buffer, as all blocks fill equally). Both are
vmaps over the block axis, so with the data sharded along it (``gpim_jax.parallel``) every device
reads and writes only its own blocks. S = 1 is the plain ring buffer (same slots, same RNG stream).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    data: Any  # pytree, each leaf [capacity, ...]
    insert_pos: jax.Array  # int32, next slot to write (within each block)
    size: jax.Array  # int32, number of valid items in the whole buffer (<= capacity)
    num_shards: int = struct.field(pytree_node=False, default=1)  # S blocks, static

    @property
    def capacity(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[0]

    @property
    def block_size(self) -> int:
        return self.capacity // self.num_shards


def buffer_init(example_item: Any, capacity: int, num_shards: int = 1) -> ReplayBuffer:
    """An empty buffer whose items look like ``example_item`` (no leading axis)."""
    if num_shards < 1 or capacity % num_shards:
        raise ValueError(f"capacity {capacity} is not divisible into {num_shards} shards")
    data = jax.tree_util.tree_map(
        lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.asarray(x).dtype), example_item
    )
    return ReplayBuffer(
        data=data, insert_pos=jnp.zeros((), jnp.int32), size=jnp.zeros((), jnp.int32), num_shards=num_shards
    )


def _blocks(x: jax.Array, s: int) -> jax.Array:
    """``[s·n, ...] -> [s, n, ...]``."""
    return x.reshape((s, x.shape[0] // s) + x.shape[1:])


def buffer_add(buffer: ReplayBuffer, items: Any) -> ReplayBuffer:
    """Insert a batch (leading axis n <= capacity); the oldest items are overwritten first.
    With S shards, items ``g·n/S … (g+1)·n/S − 1`` go to block g (n must be divisible by S)."""
    s, block = buffer.num_shards, buffer.block_size
    n = jax.tree_util.tree_leaves(items)[0].shape[0]
    if n % s:
        raise ValueError(f"cannot split {n} items into {s} buffer shards")
    if n // s > block:
        raise ValueError(f"cannot add {n} items to a buffer of capacity {buffer.capacity}")
    idx = (buffer.insert_pos + jnp.arange(n // s, dtype=jnp.int32)) % block

    def put(d, x):
        if s == 1:  # the unsharded ring, as it always was (bit-identical compiled runs)
            return d.at[idx].set(x.astype(d.dtype))
        new = jax.vmap(lambda db, xb: db.at[idx].set(xb.astype(d.dtype)))(_blocks(d, s), _blocks(x, s))
        return new.reshape(d.shape)

    return ReplayBuffer(
        data=jax.tree_util.tree_map(put, buffer.data, items),
        insert_pos=(buffer.insert_pos + n // s) % block,
        size=jnp.minimum(buffer.size + n, buffer.capacity),
        num_shards=s,
    )


def buffer_indices(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> jax.Array:
    """The slots ``buffer_sample`` reads: ``[batch_size]`` (one block) or ``[S, batch_size / S]``
    (S shards: block-relative slots, block 0's first). Depends on the buffer only through its
    size, so a loop of updates over unchanged buffers can draw them all before it starts."""
    s = buffer.num_shards
    if batch_size % s:
        raise ValueError(f"cannot split a batch of {batch_size} over {s} buffer shards")
    valid = jnp.maximum(buffer.size // s, 1)  # per block (blocks fill equally)
    if s == 1:  # the unsharded sampler and RNG stream, as they always were
        return jax.random.randint(key, (batch_size,), 0, valid)
    return jax.vmap(lambda k: jax.random.randint(k, (batch_size // s,), 0, valid))(jax.random.split(key, s))


def buffer_take(buffer: ReplayBuffer, idx: jax.Array) -> Any:
    """The items at the slots ``idx`` of ``buffer_indices``, in its order."""
    s = buffer.num_shards
    if s == 1:
        return jax.tree_util.tree_map(lambda d: d[idx], buffer.data)
    out = jax.vmap(lambda i, blocks: jax.tree_util.tree_map(lambda b: b[i], blocks))(
        idx, jax.tree_util.tree_map(lambda d: _blocks(d, s), buffer.data))
    return jax.tree_util.tree_map(lambda o: o.reshape((idx.size,) + o.shape[2:]), out)


def buffer_sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """``batch_size`` items drawn uniformly (with replacement) from the valid part; with S shards,
    ``batch_size / S`` from each block, block 0's first."""
    return buffer_take(buffer, buffer_indices(buffer, key, batch_size))
