import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
# The suite's time is mostly XLA compiling small train steps on CPU: compile them with LLVM's
# cheap pipeline (the same program, less optimised machine code; float results may differ in the
# last bits; the suite passed under both). Measured on
# the 2-core machine, `make test`: 182 passed in 510 s with the default pipeline, 325–373 s with this one.
# GPIM_TEST_FULL_OPT=1 keeps XLA's default pipeline.
if os.environ.get("GPIM_TEST_FULL_OPT") != "1":
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0"
                               " --xla_llvm_disable_expensive_passes=true").strip()

import dataclasses  # noqa: E402

import pytest  # noqa: E402

from gpim_jax.config import GPIMConfig, SACConfig  # noqa: E402


def tiny_config(**kw) -> GPIMConfig:
    """A config small enough to compile and run in seconds on CPU."""
    base = dict(
        env="nav2d",
        num_skills=4,
        num_envs=4,
        updates_per_step=2,
        buffer_size=400,
        total_env_steps=2 * 4 * 20 * 4,
        steps_per_call=2,
        eval_every=2,
        checkpoint_every=2,
        num_eval_goals=5,
        sac=SACConfig(hidden=32, batch_size=16),
    )
    base.update(kw)
    return GPIMConfig(**base)


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """A tiny finished run directory (image goals), shared by the CLI / checkpoint tests."""
    from gpim_jax.train import train

    run_dir = tmp_path_factory.mktemp("run") / "tiny"
    cfg = tiny_config()
    summary = train(cfg, run_dir, log=lambda *_: None)
    return run_dir, cfg, summary


@pytest.fixture(scope="session", autouse=True)
def _cli_docstrings_read_before_any_thread():
    """tyro reads the config classes' docstrings with ``ast.parse`` the first time it builds a
    parser (and caches them). CPython 3.11.7's AST builder keeps its recursion depth in shared
    state, so a parse racing another thread's (orbax's background threads format tracebacks,
    which parse source lines) can fail with "AST constructor recursion depth mismatch" (seen once
    in test_checkpoint_cli under xdist). Building the parsers here, before any test starts such a
    thread, fills tyro's cache so the CLI tests never parse concurrently."""
    import warnings

    import tyro

    from gpim_jax.__main__ import EvaluateArgs, TrainArgs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for cls in (TrainArgs, EvaluateArgs):
            tyro.extras.get_parser(cls)
