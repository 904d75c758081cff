"""On this GPU: does JAX's threefry kernel (jax_threefry_gpu_kernel_lowering) draw the same numbers
as JAX's default lowering? Splits, normals, uniforms and integers as GPIM draws them, compared bit for
bit, and whether the kernel's lowering was really used (its custom call in the lowered text)."""
import jax
import jax.numpy as jnp


def draws(key):
    k1, k2, k3 = jax.random.split(key, 3)
    return (jax.random.split(k1, 8), jax.random.normal(k2, (2, 2048, 6)),
            jax.random.randint(k3, (64, 512), 0, 10 ** 6), jax.random.uniform(key, (4096,)))


key = jax.random.PRNGKey(7)
out = {}
for kernel in (False, True):
    jax.config.update("jax_threefry_gpu_kernel_lowering", kernel)
    f = jax.jit(draws)
    text = f.lower(key).as_text()
    out[kernel] = jax.device_get(f(key))
    print(f"kernel={kernel}: custom call in the lowering: {'threefry2x32_ffi' in text}")
same = all(bool(jnp.array_equal(a, b)) for a, b in zip(jax.tree_util.tree_leaves(out[False]), jax.tree_util.tree_leaves(out[True])))
print(f"threefry kernel draws the same numbers as the unrolled lowering: {same} (device {jax.devices()[0].device_kind})")
