"""Data parallelism (``gpim_jax.parallel``) on 4 CPU devices, and the sharded replay buffer.

XLA reads ``--xla_force_host_platform_device_count`` when JAX starts, and this pytest process has
already started JAX with one device, so the 4-device checks run in one subprocess
(``_four_device_worker``) that prints a JSON report; the tests below assert on it.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gpim_jax.buffer import buffer_add, buffer_init, buffer_sample
from gpim_jax.config import ConfigError, SACConfig
from tests.conftest import tiny_config

ROOT = Path(__file__).resolve().parents[1]
STEPS = 3  # train calls of one train step each (the third overwrites the first: full buffers)


def small_config(**kw):
    base = dict(goal_render="state", num_envs=8, buffer_size=320, steps_per_call=1,
                sac=SACConfig(hidden=16, batch_size=16))
    base.update(kw)
    return tiny_config(**base)


def _four_device_worker() -> None:
    """Runs in the subprocess (4 CPU devices); prints one JSON line."""
    from envs import make_env
    from gpim_jax import train_step as ts
    from gpim_jax.parallel import data_mesh, resolve, shard_state

    assert jax.device_count() == 4, jax.devices()
    env = make_env("nav2d")
    out = {}
    traces = []
    plain_step = ts.GPIM.train_step

    def counted(self, state):
        traces.append(1)  # runs only while tracing
        return plain_step(self, state)

    ts.GPIM.train_step = counted

    def run(cfg):
        call = ts.make_train_call(cfg, env)
        state = ts.init_state(cfg, env)
        metrics = []
        for _ in range(STEPS):
            state, m = call(state)
            metrics.append({k: float(v) for k, v in m.items()})
        return call, state, metrics

    # S = 4 shards on the 4-device mesh ...
    call, state, sharded = run(small_config(data_parallel="on"))
    out["traces"] = len(traces)
    out["cache_size"] = call._cache_size() if hasattr(call, "_cache_size") else None
    params = {"mu": state.mu, "theta": state.theta, "disc": state.disc}
    out["params_replicated"] = all(
        len(x.addressable_shards) == 4 and x.sharding.is_fully_replicated
        and all(np.array_equal(np.asarray(s.data), np.asarray(x.addressable_shards[0].data)) for s in x.addressable_shards)
        for x in jax.tree_util.tree_leaves(params)
    )
    out["buffer_shards"] = {
        name: [[s.device.id, s.index[0].start, s.index[0].stop, s.data.shape[0]] for s in x.addressable_shards]
        for name, x in state.mu_buffer.data.items()
    }
    out["buffer_size"] = int(state.mu_buffer.size)
    hlo = call.lower(state).compile().as_text()
    ops = r"all-gather|all-reduce|all-to-all|collective-permute|reduce-scatter"
    out["collectives"] = sorted({(op, shape) for shape, op in re.findall(rf"= (.+?) ({ops})(?:-start)?\(", hlo)})
    # a checkpoint of the sharded state restores onto the mesh, equal
    import tempfile

    from gpim_jax import checkpoint
    from gpim_jax.train import abstract_state, build

    with tempfile.TemporaryDirectory() as tmp:
        checkpoint.save(tmp, state, 3)
        restored = checkpoint.restore(tmp, abstract_state(build(small_config(data_parallel="on"))))
    pairs = list(zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(restored)))
    out["restored_equal"] = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in pairs)
    out["restored_same_sharding"] = all(a.sharding == b.sharding for a, b in pairs)
    # ... and the same S = 4 on one device
    _, single_state, single = run(small_config(data_parallel="off", data_shards=4))
    out["sharded"], out["single"] = sharded, single
    leaves = lambda s: [np.asarray(x) for x in jax.tree_util.tree_leaves((s.mu.params, s.theta.params, s.disc.params))]  # noqa: E731
    out["max_param_diff"] = max(float(np.max(np.abs(a - b))) for a, b in zip(leaves(state), leaves(single_state)))
    out["single_device"] = [d.id for d in jax.tree_util.tree_leaves(single_state)[0].devices()]
    # a one-device state placed with shard_state enters the same compiled call
    n_traces = len(traces)
    call(shard_state(single_state, data_mesh()))
    out["retraced_after_shard_state"] = len(traces) - n_traces
    out["cache_size_after_shard_state"] = call._cache_size() if hasattr(call, "_cache_size") else None

    errors = {}
    for name, kw in {"not_multiple": dict(data_parallel="on", data_shards=2),
                     "one_per_device": dict(data_parallel="on", num_envs=6)}.items():
        try:
            resolve(small_config(**kw))
            errors[name] = None
        except ConfigError as e:
            errors[name] = str(e)
    out["errors"] = errors
    print(json.dumps(out))


@pytest.fixture(scope="module")
def four_devices():
    env = {**os.environ, "JAX_PLATFORMS": "cpu",
           "XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()}
    code = "from tests.test_parallel import _four_device_worker; _four_device_worker()"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_sharded_call_compiles_once(four_devices):
    assert four_devices["traces"] == 1  # traced once over 3 calls
    assert four_devices["cache_size"] in (None, 1)
    assert four_devices["retraced_after_shard_state"] == 0
    assert four_devices["cache_size_after_shard_state"] in (None, 1)


def test_parameters_replicated_and_buffers_sharded(four_devices):
    assert four_devices["params_replicated"]
    assert four_devices["buffer_size"] == 320  # 3 steps x 160 transitions into 320 slots
    for name, shards in four_devices["buffer_shards"].items():
        # one block of 320 / 4 slots on each device, block d on device d
        assert sorted(shards) == [[d, 80 * d, 80 * (d + 1), 80] for d in range(4)], name


def test_sharded_checkpoint_restores_onto_the_mesh(four_devices):
    assert four_devices["restored_equal"] and four_devices["restored_same_sharding"]


def test_no_buffer_sized_collectives(four_devices):
    """The partitioned step communicates only gradients / metrics / the small per-env goal batch:
    nothing with a buffer's slot count (320, or a block's 80) crosses devices."""
    ops = {op for op, _ in four_devices["collectives"]}
    assert "all-reduce" in ops  # the gradients
    for op, shape in four_devices["collectives"]:
        dims = {int(d) for dims in re.findall(r"\w\[([\d,]*)\]", shape) for d in dims.split(",") if d}
        assert not dims & {320, 80}, (op, shape)


def test_sharded_equals_single_device_with_same_shards(four_devices):
    assert four_devices["single_device"] == [0]
    for a, b in zip(four_devices["sharded"], four_devices["single"]):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5, err_msg=k)
    assert four_devices["max_param_diff"] < 1e-4


def test_device_dependent_shard_errors_are_one_line(four_devices):
    e = four_devices["errors"]
    assert e["not_multiple"] and "not a multiple of the 4 devices" in e["not_multiple"] and "\n" not in e["not_multiple"]
    assert e["one_per_device"] and e["one_per_device"].startswith("num_envs 6 is not divisible by data_shards 4 (one per device)")


# -- one device -----------------------------------------------------------------------------

def _old_add(buf, items):  # the buffer before shards, verbatim
    capacity = buf.capacity
    n = jax.tree_util.tree_leaves(items)[0].shape[0]
    idx = (buf.insert_pos + jnp.arange(n, dtype=jnp.int32)) % capacity
    data = jax.tree_util.tree_map(lambda d, x: d.at[idx].set(x.astype(d.dtype)), buf.data, items)
    return buf.replace(data=data, insert_pos=(buf.insert_pos + n) % capacity,
                       size=jnp.minimum(buf.size + n, capacity))


def _old_sample(buf, key, batch_size):
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return jax.tree_util.tree_map(lambda d: d[idx], buf.data)


def test_one_shard_is_the_old_buffer():
    new = old = buffer_init({"x": jnp.zeros((2,)), "i": jnp.zeros((), jnp.int32)}, 50, num_shards=1)
    for step in range(4):  # 4 x 20 items into 50 slots: wraps around
        items = {"x": jnp.full((20, 2), step, jnp.float32), "i": jnp.arange(20 * step, 20 * step + 20, dtype=jnp.int32)}
        new, old = buffer_add(new, items), _old_add(old, items)
        for a, b in zip(jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(old)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        key = jax.random.PRNGKey(step)
        for a, b in zip(jax.tree_util.tree_leaves(buffer_sample(new, key, 32)), jax.tree_util.tree_leaves(_old_sample(old, key, 32))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_shards_write_and_sample_their_own_blocks():
    buf = buffer_init({"i": jnp.zeros((), jnp.int32)}, 40, num_shards=4)  # 4 blocks of 10
    buf = buffer_add(buf, {"i": jnp.arange(12, dtype=jnp.int32)})  # group g = items 3g..3g+2 -> block g
    data = np.asarray(buf.data["i"]).reshape(4, 10)
    np.testing.assert_array_equal(data[:, :3], np.arange(12).reshape(4, 3))
    assert int(buf.insert_pos) == 3 and int(buf.size) == 12
    s = np.asarray(jax.jit(buffer_sample, static_argnums=2)(buf, jax.random.PRNGKey(0), 400)["i"]).reshape(4, 100)
    for g in range(4):  # 100 draws per block, all from its 3 valid slots
        assert set(s[g].tolist()) == {3 * g, 3 * g + 1, 3 * g + 2}


def test_flatten_groups_envs_by_shard():
    from envs import make_env
    from gpim_jax.train_step import GPIM

    gpim = GPIM(small_config(data_shards=4), make_env("nav2d"))
    x = jnp.arange(3 * 8).reshape(3, 8)  # [T, B] = t * 8 + b
    flat = np.asarray(gpim.flatten(x)).reshape(4, 3, 2)  # block g: env 2g, 2g+1 at t = 0, 1, 2
    np.testing.assert_array_equal(flat[1], [[2, 3], [10, 11], [18, 19]])
    assert GPIM(small_config(), make_env("nav2d")).num_shards == 1  # one device: one shard


@pytest.mark.parametrize("kw, message", [
    (dict(num_envs=6, data_shards=4), "num_envs 6 is not divisible by data_shards 4"),
    (dict(sac=SACConfig(batch_size=18), data_shards=4), "sac.batch_size 18 is not divisible by data_shards 4"),
    (dict(buffer_size=322, data_shards=4), "buffer_size 322 is not divisible by data_shards 4"),
    (dict(data_shards=-1), "data_shards must be >= 0"),
    (dict(data_parallel="maybe"), "data_parallel must be auto, on or off"),
])
def test_bad_shard_config_is_one_line_error(kw, message):
    with pytest.raises(ConfigError) as e:
        small_config(**kw)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_cli_rejects_bad_shards_in_one_line(tmp_path, capsys):
    from gpim_jax.__main__ import main

    assert main(["train", "--data-shards", "3", "--run-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "num_envs 64 is not divisible by data_shards 3" in err[0], err
