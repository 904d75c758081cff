"""Orbax checkpoints of the *whole* train state, with the config stored beside it.

A run directory holds ``config.json`` and ``checkpoints/<step>/`` (orbax ``StandardSave`` of the
full ``GPIMState``: both SAC states with optimizer states and targets, q_φ and its optimizer
state, both replay buffers, the RNG key and the counters). Resuming therefore continues the run
exactly; nothing is re-initialised. Orbax writes each step to a temporary folder and renames it
when complete, so an interrupted save never replaces a good checkpoint.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Optional

import jax
import orbax.checkpoint as ocp

from gpim_jax.config import GPIMConfig


class CheckpointError(ValueError):
    """Missing, corrupt or mismatched run directory / checkpoint."""


CONFIG_FILE = "config.json"


def _manager(run_dir: Path, create: bool) -> ocp.CheckpointManager:
    return ocp.CheckpointManager(
        (Path(run_dir) / "checkpoints").absolute(),
        options=ocp.CheckpointManagerOptions(max_to_keep=2, create=create),
        item_handlers=ocp.StandardCheckpointHandler(),  # also lets item_metadata read the saved tree
    )


def write_config(run_dir: Path, config: GPIMConfig) -> None:
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / (CONFIG_FILE + ".tmp")
    tmp.write_text(config.to_json())
    tmp.replace(run_dir / CONFIG_FILE)


def read_config(run_dir: Path) -> GPIMConfig:
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"no run directory at {run_dir}")
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise CheckpointError(f"run directory {run_dir} has no {CONFIG_FILE}")
    try:
        return GPIMConfig.from_json(path.read_text())
    except (json.JSONDecodeError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path} is not a valid gpim_jax config: {str(e).splitlines()[0]}") from None


def latest_step(run_dir: Path) -> Optional[int]:
    ckpt = Path(run_dir) / "checkpoints"
    if not ckpt.is_dir():
        return None
    steps = [int(p.name) for p in ckpt.iterdir() if p.is_dir() and p.name.isdigit()]
    return max(steps) if steps else None


def save(run_dir: Path, state, step: int) -> None:
    mngr = _manager(run_dir, create=True)
    mngr.save(int(step), args=ocp.args.StandardSave(state), force=True)
    mngr.wait_until_finished()
    mngr.close()


def _arrays(tree) -> Counter:
    """The (shape, dtype) of every array leaf of a state, an abstract state or orbax metadata."""
    return Counter((tuple(x.shape), str(x.dtype)) for x in jax.tree_util.tree_leaves(tree))


def _check_matches(mngr: ocp.CheckpointManager, run_dir: Path, abstract_state, step: int) -> None:
    """Compare the saved arrays' shapes and dtypes (orbax metadata, no array is read) with
    ``abstract_state``'s; a one-line CheckpointError if they differ. Checking first keeps a
    mismatch from reaching orbax's restore, which fails inside its background threads."""
    meta = mngr.item_metadata(step)
    saved, want = _arrays(getattr(meta, "tree", meta)), _arrays(abstract_state)
    if saved != want:
        missing, extra = want - saved, saved - want
        raise CheckpointError(
            f"checkpoint {step} in {run_dir} does not match its config: {sum(missing.values())} expected "
            f"arrays (shape, dtype) not saved, e.g. {next(iter(missing), None)}; "
            f"{sum(extra.values())} saved ones not expected, e.g. {next(iter(extra), None)}"
        )


def restore(run_dir: Path, abstract_state, step: Optional[int] = None):
    """Restore into the structure of ``abstract_state`` (e.g. ``jax.eval_shape`` of init)."""
    step = latest_step(run_dir) if step is None else step
    if step is None:
        raise CheckpointError(f"run directory {run_dir} has no checkpoint (checkpoints/ is empty or missing)")
    mngr = _manager(run_dir, create=False)
    try:
        _check_matches(mngr, run_dir, abstract_state, step)
        state = mngr.restore(step, args=ocp.args.StandardRestore(abstract_state))
    except CheckpointError:
        raise
    except Exception as e:  # orbax raises many types for corrupt / mismatched trees
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:300]
        raise CheckpointError(
            f"checkpoint {step} in {run_dir} is corrupt or does not match its config: {first}"
        ) from None
    finally:
        mngr.close()
    jax.tree_util.tree_map(lambda a, b: None, state, abstract_state)  # same structure
    if all(getattr(a, "sharding", None) is None for a in jax.tree_util.tree_leaves(abstract_state)):
        # Orbax hands back arrays committed to a device; a fresh init_state's are not, and jit
        # lowers the two differently (sharding annotations), so the train call compiled for a
        # fresh state would compile again for a restored one (and miss a persistent cache).
        # Placed afresh from host memory, the restored state is uncommitted like a fresh one
        # (the restored device copy is dropped first: the state is never on the device twice).
        host = jax.device_get(state)
        del state
        return jax.device_put(host)
    return state
