import jax
import jax.numpy as jnp
import numpy as np

from gpim_jax.buffer import buffer_add, buffer_init, buffer_sample


def _items(start, n):
    x = jnp.arange(start, start + n, dtype=jnp.float32)
    return {"x": x, "v": jnp.stack([x, -x], axis=-1), "i": jnp.arange(start, start + n, dtype=jnp.int32)}


def test_wraparound_keeps_newest():
    buf = buffer_init({"x": jnp.zeros(()), "v": jnp.zeros((2,)), "i": jnp.zeros((), jnp.int32)}, 10)
    add = jax.jit(buffer_add, donate_argnums=0)
    buf = add(buf, _items(0, 7))
    assert int(buf.size) == 7 and int(buf.insert_pos) == 7
    buf = add(buf, _items(7, 7))  # 14 items into 10 slots: 0..3 are overwritten
    assert int(buf.size) == 10 and int(buf.insert_pos) == 4
    stored = sorted(np.asarray(buf.data["i"]).tolist())
    assert stored == list(range(4, 14))
    # each slot's fields stay together
    np.testing.assert_array_equal(np.asarray(buf.data["v"][:, 0]), np.asarray(buf.data["x"]))
    np.testing.assert_array_equal(np.asarray(buf.data["v"][:, 1]), -np.asarray(buf.data["x"]))
    # slot (start + k) % capacity holds item start + k
    assert np.asarray(buf.data["i"]).tolist() == [10, 11, 12, 13, 4, 5, 6, 7, 8, 9]


def test_sample_only_valid_items():
    buf = buffer_init({"i": jnp.zeros((), jnp.int32)}, 100)
    buf = buffer_add(buf, {"i": jnp.arange(1, 6, dtype=jnp.int32)})  # 5 valid, 95 zero slots
    s = jax.jit(buffer_sample, static_argnums=2)(buf, jax.random.PRNGKey(0), 512)
    vals = np.asarray(s["i"])
    assert vals.min() >= 1 and vals.max() <= 5  # never an empty (zero) slot
    assert set(vals.tolist()) == {1, 2, 3, 4, 5}


def test_add_is_not_a_roll():
    """Inserting n items touches n slots only: the rest of the buffer is unchanged."""
    buf = buffer_init({"i": jnp.zeros((), jnp.int32)}, 8)
    buf = buffer_add(buf, {"i": jnp.arange(1, 9, dtype=jnp.int32)})
    before = np.asarray(buf.data["i"]).copy()
    buf = buffer_add(buf, {"i": jnp.array([100, 101], jnp.int32)})
    after = np.asarray(buf.data["i"])
    assert after.tolist() == [100, 101] + before[2:].tolist()
