"""benchmarks.step_variants: every rollout layout it times computes head's lockstep rollout
(same trajectories and goals), except the cost probe; interleave round-trips size-0 leaves."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks import step_variants as sv
from envs import make_env
from gpim_jax.train_step import GPIM, deinterleave, interleave
from tests.conftest import tiny_config


def test_rollout_layouts_agree_with_head():
    cfg = tiny_config(goal_render="state", goal_mode="trajectory", num_envs=3)
    g = GPIM(cfg, make_env("nav2d"))
    assert g.lockstep
    state = jax.jit(g.init)(jax.random.PRNGKey(0))
    skill = jax.random.randint(jax.random.PRNGKey(1), (3,), 0, cfg.num_skills)
    outs = {name: jax.jit(lambda mp, tp, k, f=f: f(g, mp, skill, tp, k))(
        state.mu.params, state.theta.params, jax.random.PRNGKey(2)) for name, f in sv.ROLLOUTS.items()}
    ref = jax.tree_util.tree_leaves(outs["head"])
    for name, out in outs.items():
        gap = max(float(np.abs(np.asarray(a, float) - np.asarray(b, float)).max())
                  for a, b in zip(jax.tree_util.tree_leaves(out), ref))
        if name == "probe_nowhere":  # π_θ's envs step at i = 0 too: not the same rollout
            assert gap > 1e-3, name
        else:
            assert gap == 0.0, (name, gap)


def test_interleave_handles_size_zero_leaves():
    a, b = jnp.zeros((3, 0, 2)), jnp.ones((3, 0, 2))
    x = interleave(a, b)
    assert x.shape == (6, 0, 2) and [y.shape for y in deinterleave(x)] == [(3, 0, 2)] * 2
    a, b = jnp.arange(3.0), -jnp.arange(3.0) - 1
    np.testing.assert_array_equal(np.asarray(interleave(a, b)), [0, -1, 1, -2, 2, -3])
    np.testing.assert_array_equal(np.asarray(deinterleave(interleave(a, b))[1]), np.asarray(b))


def test_bad_variant_names_fail_before_anything_compiles(capsys):
    import pytest

    for args in (["--rollouts", "head,bogus"], ["--update-variants", "unroll0"], ["--update-variants", "fast"]):
        with pytest.raises(SystemExit) as e:
            sv.main(args + ["--out", "/nonexistent/x.json"])
        assert e.value.code == 2
        assert "unknown" in capsys.readouterr().err


def test_update_variant_parts_combine():
    assert sv.variant_settings("default") == ({}, None)
    over, opts = sv.variant_settings("parallel+unroll2+twin")
    assert over == {"parallel_disc": True, "update_unroll": 2,
                    "sac": {"parallel_update": True, "stacked_critic": False}} and opts is None
    over, opts = sv.variant_settings("psac+cmdopts")
    assert over == {"sac": {"parallel_update": True}}
    assert opts == {"xla_gpu_command_buffer_scheduling_mode": "CONCURRENT",
                    "xla_gpu_enable_command_buffer": "FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL",
                    "xla_gpu_autotune_max_solutions": "4", "xla_gpu_dot_merger_threshold_mb": "0",
                    "xla_gpu_experimental_enable_fusion_autotuner": "false"}
    assert sv.variant_settings("seq")[0] == {"parallel_disc": False, "sac": {"parallel_update": False}}
    over, opts = sv.variant_settings("fold+lt+notriton+twin")
    assert over == {"sac": {"fold_bias": True, "stacked_critic": False}, "disc": {"fold_bias": True}}
    assert opts == {"xla_gpu_enable_cublaslt": True, "xla_gpu_enable_triton_gemm": False}
    assert sv.variant_settings("metrics64+unroll2") == ({"metrics_every": 64, "update_unroll": 2}, None)


def test_update_loop_trips_follow_the_chunks_and_the_unroll():
    from benchmarks.hlo_census import update_loop_trips
    from tests.conftest import tiny_config

    assert update_loop_trips(tiny_config(updates_per_step=64)) == 64
    assert update_loop_trips(tiny_config(updates_per_step=64, update_unroll=2)) == 32
    assert update_loop_trips(tiny_config(updates_per_step=64, metrics_every=16)) == 16
    assert update_loop_trips(tiny_config(updates_per_step=64, metrics_every=16, update_unroll=4)) == 4
    with pytest.raises(SystemExit):
        sv.main(["--update-variants", "parallel+fast", "--out", "/nonexistent/x.json"])


def test_a_failed_row_records_its_error_and_the_rest_run(tmp_path, monkeypatch):
    import json

    def measure(variant, n, calls, small=False, goal_render="state", hlo_dir=None):
        if variant == "cmdopts":
            raise RuntimeError("options rejected")
        return {"part": "update", "variant": variant, "n": n, "steady_call_s": 1.0, "env_steps_per_s": 2.0,
                "lower_s": 0.0, "compile_s": 0.0, "call_s": [1.0]}

    monkeypatch.setattr(sv, "measure_update", measure)
    out = tmp_path / "sv.json"
    rows = sv.main(["--parts", "update", "--update-envs", "4", "--update-variants", "cmdopts,seq", "--out", str(out)])
    assert [r["variant"] for r in rows] == ["cmdopts", "seq"]
    assert rows[0]["error"] == "RuntimeError: options rejected" and rows[1]["steady_call_s"] == 1.0
    assert json.loads(out.read_text())["rows"] == rows


def test_hlo_stats_counts_the_gemm_calls_of_a_compiled_text():
    """The GEMM counts a step_variants row records (to see that a compile option acted), on a
    made-up text in the optimized HLO's spelling: 2 Triton GEMM fusions (both spellings), 1
    cuBLASLt call, 1 cuBLAS GEMM; no update loop of that trip count in it."""
    text = "\n".join([
        'a = f32[2] fusion(x), kind=kCustom, backend_config={"fusion_backend_config":{"kind":"__triton_gemm"}}',
        'b = f32[2] fusion(x), kind=kCustom, backend_config={"fusion_backend_config":{"kind":"__triton_nested_gemm_fusion"}}',
        'c = f32[2] custom-call(x), custom_call_target="__cublas$lt$matmul"',
        'd = f32[2] custom-call(x), custom_call_target="__cublas$gemm"',
        'e = f32[2] custom-call(x), custom_call_target="__cublas$triangularSolve"'])
    stats = sv.hlo_stats(text, updates=7)
    assert (stats["triton_gemm_fusions"], stats["cublas_lt_calls"], stats["cublas_calls"]) == (2, 1, 1)
    assert stats["update_loop_ops"] is None
