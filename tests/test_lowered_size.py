"""benchmarks.lowered_size: the operation count of a program lowered for CUDA on this CPU, and how
much of it is threefry (issue 5, P4: session 55 measured JAX's threefry kernel with it)."""

import jax

from benchmarks.lowered_size import config_set, inlined_ops, lowered_text
from envs import make_env
from gpim_jax.config import preset, with_overrides

THREEFRY_KERNEL = "cu_threefry2x32_ffi"


def test_inlined_ops_counts_each_call_site():
    """A function called from two places counts twice; constants do not count; custom calls are named."""
    text = """
module @m {
  func.func public @main(%a: tensor<f32>) -> tensor<f32> {
    %c = stablehlo.constant dense<1.0> : tensor<f32>
    %0 = call @f(%a) : (tensor<f32>) -> tensor<f32>
    %1 = call @f(%0) : (tensor<f32>) -> tensor<f32>
    %2 = stablehlo.add %1, %c : tensor<f32>
    return %2 : tensor<f32>
  }
  func.func private @f(%x: tensor<f32>) -> tensor<f32> {
    %0:2 = call @threefry2x32(%x) : (tensor<f32>) -> (tensor<f32>, tensor<f32>)
    %1 = stablehlo.multiply %0#0, %x : tensor<f32>
    return %1 : tensor<f32>
  }
  func.func private @threefry2x32(%x: tensor<f32>) -> (tensor<f32>, tensor<f32>) {
    %0 = stablehlo.xor %x, %x : tensor<f32>
    %1 = stablehlo.add %0, %x : tensor<f32>
    %2 = stablehlo.custom_call @cu_threefry2x32_ffi(%1) : (tensor<f32>) -> tensor<f32>
    return %1, %2 : tensor<f32>, tensor<f32>
  }
}"""
    # main: add (1) + 2 × f (multiply 1 + threefry 3: xor, add, custom_call)
    assert inlined_ops(text) == {"total": 9, "threefry": 6, "custom_calls": {THREEFRY_KERNEL: 1}}


def test_threefry_kernel_lowering_shrinks_a_random_draw():
    """Lowered for CUDA here, a normal draw is dozens of integer ops unrolled and one kernel call
    with the kernel lowering on; the setting is restored after the block."""
    before = jax.config.jax_threefry_gpu_kernel_lowering
    f = jax.jit(lambda k: jax.random.normal(k, (64,)) + 1.0)
    sizes = {}
    for kernel in (False, True):
        with config_set("jax_threefry_gpu_kernel_lowering", kernel):
            sizes[kernel] = inlined_ops(f.trace(jax.random.PRNGKey(0)).lower(lowering_platforms=("cuda",)).as_text())
    assert jax.config.jax_threefry_gpu_kernel_lowering == before
    assert sizes[False]["threefry"] >= 80 and THREEFRY_KERNEL not in sizes[False]["custom_calls"]
    assert sizes[True]["custom_calls"].get(THREEFRY_KERNEL) == 1 and sizes[True]["threefry"] < 20
    assert sizes[False]["total"] - sizes[True]["total"] >= 60


def test_train_call_lowered_for_cuda_has_threefry_in_it():
    """The GPIM train call (nav2d, small) lowers for CUDA on a CPU; a sizeable part of it is
    threefry, and the kernel lowering replaces that part by kernel calls."""
    cfg = with_overrides(preset("nav2d", accelerator=False),
                         {"num_envs": 4, "updates_per_step": 2, "buffer_size": 256,
                          "sac": {"batch_size": 8, "hidden": 16}})
    env = make_env("nav2d")
    unrolled = inlined_ops(lowered_text(cfg, env, kernel=False))
    kernel = inlined_ops(lowered_text(cfg, env, kernel=True))
    # (here 9,505 ops, 5,307 of them threefry's; with the kernel 4,378, 13 kernel calls in the text)
    assert unrolled["threefry"] > 0.3 * unrolled["total"], unrolled
    assert kernel["custom_calls"].get(THREEFRY_KERNEL, 0) >= 5 and kernel["threefry"] < 0.1 * unrolled["threefry"]
    # the rest of the program is the same: only threefry's part shrank
    assert abs((unrolled["total"] - unrolled["threefry"]) - (kernel["total"] - kernel["threefry"])) < 0.02 * unrolled["total"]
