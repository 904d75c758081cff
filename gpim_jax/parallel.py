"""Data parallelism over devices with ``jax.sharding``: one jitted train call, SPMD-partitioned.

A 1-D :class:`~jax.sharding.Mesh` over the devices with axis ``"data"``. In the train state the
replay buffers' data leaves are sharded along their first (slot) axis — device d holds buffer
blocks ``d·S/D … (d+1)·S/D − 1`` of the S logical shards (``config.data_shards``) — and everything
else (parameters, targets, optimizer states, the RNG key, counters, buffer pointers) is
replicated. Inside the step the B environments are constrained to the same axis, so env group s
(envs ``s·B/S … (s+1)·B/S − 1``) rolls out on the device that holds buffer block s and writes only
there; each update samples ``batch/S`` items per block on its own device (``gpim_jax.buffer``).
Losses are means over the sharded batch, so the XLA partitioner all-reduces the gradients and
every device applies the same update: the parameters stay replicated without an explicit
``pmean``. Nothing buffer-sized crosses devices; the only all-gathers are of the B goal views and
skills that ``GPIM.hold_out`` draws substitutes from.

Selection: ``config.data_parallel`` "auto" (default: on when ``jax.device_count() > 1``), "on" or
"off". The results depend on S only: S shards on S devices and S shards on one device compute the
same losses up to float reduction order (``tests/test_parallel.py`` checks this on 4 CPU devices).

Multi-host (not tested here: no multi-host machine was available). Call
``jax.distributed.initialize()`` (on a cluster with SLURM / Cloud TPU / Open MPI the arguments are
found automatically; elsewhere pass ``coordinator_address``, ``num_processes``, ``process_id`` and
``local_device_ids``)
in every process before anything else touches JAX (``python -m gpim_jax`` does not: the README
has a one-line launcher), and start the same train command and config in each process. ``jax.devices()`` then lists every process's devices, so the
mesh spans the hosts and ``num_envs`` / ``sac.batch_size`` / ``buffer_size`` are the global
numbers. The state is created on the devices by a jitted init with these output shardings (the
same seed in every process), so no host array has to be split. Checkpoints are orbax's (which
writes sharded arrays from every process); what is untested is that path end to end, and the
evaluation calls, which mix the sharded state with goal arrays built in each process.
"""

from __future__ import annotations

from typing import Any, Optional

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from gpim_jax.buffer import ReplayBuffer
from gpim_jax.config import ConfigError, GPIMConfig

DATA = "data"  # the mesh axis: environments and replay-buffer blocks


def data_parallel_enabled(config: GPIMConfig) -> bool:
    if config.data_parallel == "auto":
        return jax.device_count() > 1
    return config.data_parallel == "on"


def data_mesh(devices=None) -> Mesh:
    """A 1-D mesh (axis ``"data"``) over ``devices`` (default: all of ``jax.devices()``)."""
    return Mesh(np.asarray(jax.devices() if devices is None else devices), (DATA,))


def resolve(config: GPIMConfig) -> tuple[Optional[Mesh], int]:
    """``(mesh or None, S)``: the mesh when data parallelism is on, and the number of data shards.
    Raises a one-line ConfigError (before anything compiles) when they do not fit together."""
    mesh = data_mesh() if data_parallel_enabled(config) else None
    n_dev = 1 if mesh is None else mesh.size
    shards = config.data_shards or n_dev
    if not config.data_shards:
        config.check_data_shards(shards, " (one per device)")
    if shards % n_dev:
        raise ConfigError(
            f"data_shards {shards} is not a multiple of the {n_dev} devices of the data-parallel mesh; "
            f"use a multiple of {n_dev} or data_parallel off"
        )
    return mesh, shards


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P())


def state_shardings(state: Any, mesh: Mesh) -> Any:
    """Shardings for a train state (arrays or ``jax.eval_shape`` structs): every replay buffer's
    data leaves split along the slot axis, everything else replicated."""
    rep, split = replicated(mesh), NamedSharding(mesh, P(DATA))

    def one(x):
        if isinstance(x, ReplayBuffer):
            return x.replace(data=jax.tree_util.tree_map(lambda _: split, x.data), insert_pos=rep, size=rep)
        return rep

    return jax.tree_util.tree_map(one, state, is_leaf=lambda x: isinstance(x, ReplayBuffer))


def shard_state(state: Any, mesh: Mesh) -> Any:
    """``state`` placed on ``mesh`` (e.g. a restored checkpoint or a single-device state)."""
    return jax.device_put(state, state_shardings(state, mesh))


def constrain_envs(tree: Any, mesh: Optional[Mesh], axis: int = 0) -> Any:
    """Inside a jitted step: split ``tree``'s env axis ``axis`` over the mesh (no-op without one)."""
    if mesh is None:
        return tree
    return jax.lax.with_sharding_constraint(tree, NamedSharding(mesh, P(*([None] * axis), DATA)))
