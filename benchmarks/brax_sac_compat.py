"""Shims that let ``brax.training`` (brax 0.14.2) run on the jax of this project (0.10 / 0.11).

We never edit site-packages. :func:`brax_training_compat` is a context manager that installs each
replacement *only where the name is missing* and removes it again on exit, so nothing leaks into
the rest of the process (the GPIM code never sees the shim).

Shims (see :data:`SHIMS`):

* ``jax.device_put_replicated(x, devices)`` was removed from jax (it is gone in 0.10).
  ``brax.training.agents.sac.train._init_training_state`` (and ``brax.training.pmap
  .bcast_local_devices``, PPO, APG) call it to give every local device a copy of the training
  state before the ``jax.pmap``-ed epochs. The replacement stacks ``len(devices)`` copies of each
  leaf along a new leading axis and ``jax.device_put``-s the result sharded along that axis over
  the devices (a 1-d mesh), which is what the ``shard_map``-based ``jax.pmap`` of jax >= 0.10
  expects of a pmapped argument, and what ``brax``'s ``_unpmap`` reads back
  (``x.addressable_shards[0].data.squeeze(0)``).
"""

from __future__ import annotations

import contextlib
from typing import Any, Iterator, Sequence

import jax
import jax.numpy as jnp
import numpy as np


def replicate_tree(x: Any, n: int) -> Any:
    """``n`` copies of every leaf of ``x`` stacked on a new leading axis: ``[n, *leaf.shape]``,
    same dtype."""

    def stack(leaf):
        leaf = jnp.asarray(leaf)
        return jnp.broadcast_to(leaf[None], (n,) + leaf.shape)

    return jax.tree_util.tree_map(stack, x)


def device_put_replicated(x: Any, devices: Sequence[Any]) -> Any:
    """The removed ``jax.device_put_replicated``: :func:`replicate_tree` with ``n = len(devices)``,
    placed with copy ``i`` on ``devices[i]`` (sharded along the new axis over a 1-d mesh)."""
    devices = list(devices)
    if not devices:
        raise ValueError("device_put_replicated needs at least one device")
    mesh = jax.sharding.Mesh(np.asarray(devices), ("i",))  # "i": brax's pmap axis name
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("i"))
    return jax.device_put(replicate_tree(x, len(devices)), sharding)


# name in the ``jax`` namespace -> replacement
SHIMS = {"device_put_replicated": device_put_replicated}


def missing() -> list[str]:
    """The names of :data:`SHIMS` that this jax lacks (the ones :func:`brax_training_compat` installs)."""
    return [f"jax.{name}" for name in SHIMS if not hasattr(jax, name)]


@contextlib.contextmanager
def brax_training_compat() -> Iterator[list[str]]:
    """Install the missing names of :data:`SHIMS` into ``jax`` for the ``with`` block; yields the
    list of installed names (empty on a jax that still has them all)."""
    installed = []
    for name, fn in SHIMS.items():
        if not hasattr(jax, name):
            setattr(jax, name, fn)
            installed.append(name)
    try:
        yield [f"jax.{n}" for n in installed]
    finally:
        for name in installed:
            if getattr(jax, name, None) is SHIMS[name]:
                delattr(jax, name)
