import json
import logging

import jax
import numpy as np
import pytest

from gpim_jax import checkpoint
from gpim_jax.__main__ import main
from gpim_jax.train import abstract_state, build, load_run
from gpim_jax.train_step import init_state, make_train_call
from tests.conftest import tiny_config


def _leaves_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_checkpoint_round_trip_restores_identical_state(trained_run, tmp_path):
    run_dir, cfg, _ = trained_run
    gpim, state = load_run(run_dir)  # a finished run: optimizer states, targets, buffers all non-trivial
    host = jax.device_get(state)
    checkpoint.save(tmp_path, state, int(state.train_steps))
    restored = checkpoint.restore(tmp_path, abstract_state(gpim))
    _leaves_equal(host, restored)
    assert int(restored.mu.actor_opt_state[0].count) == int(state.train_steps) * cfg.updates_per_step > 0
    # continuing from the restored state is the same computation as continuing from the original
    call = make_train_call(cfg, gpim.env)
    a, ma = call(state)
    b, mb = call(restored)
    _leaves_equal(jax.device_get(a), jax.device_get(b))
    _leaves_equal(ma, mb)
    # a restored state enters the program compiled for a fresh one (orbax's committed arrays
    # would lower with sharding annotations: a second compile of the same call)
    call(init_state(cfg, gpim.env))
    assert call._cache_size() == 1


def test_checkpoint_mismatch_is_one_line_error(trained_run):
    run_dir, cfg, _ = trained_run  # (restoring only reads it)
    other = build(tiny_config(sac=cfg.sac.__class__(hidden=48, batch_size=16)))
    with pytest.raises(checkpoint.CheckpointError, match="does not match") as e:
        checkpoint.restore(run_dir, abstract_state(other))
    assert "\n" not in str(e.value)


def test_resume_continues_and_refuses_to_overwrite(trained_run, tmp_path, capsys):
    run_dir, cfg, summary = trained_run
    assert (run_dir / "curve.png").is_file() and (run_dir / "summary.json").is_file()
    assert summary["env_steps"] == cfg.total_env_steps
    gpim, state = load_run(run_dir)
    assert int(state.env_steps) == cfg.total_env_steps
    # a fresh train into the same dir would destroy the run: refused with one line
    code = main(["train", "--env", "nav2d", "--run-dir", str(run_dir)])
    assert code == 2 and "already holds checkpoints" in capsys.readouterr().err


def _no_compile(caplog, fn):
    jax.config.update("jax_log_compiles", True)
    try:
        with caplog.at_level(logging.DEBUG):
            out = fn()
    finally:
        jax.config.update("jax_log_compiles", False)
    import threading

    # only this thread's compiles: orbax may still be finishing a background read of an earlier test
    me = threading.get_ident()
    assert not [r for r in caplog.records if r.thread == me and "Compiling" in r.getMessage()], "compiled before failing"
    return out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--env", "nope"], "unknown env 'nope'"),
        (["train", "--total-env-steps", "-5"], "total_env_steps must be > 0"),
        (["train", "--num-skills", "1"], "num_skills (K) must be >= 2"),
        (["train", "--buffer-size", "0"], "buffer_size must be >= 1"),
        (["train", "--goal-render", "sketch"], "no goal render 'sketch'"),
        (["train", "--env-kwargs", "[1]"], "env_kwargs must be a JSON object"),
        (["train", "--env-kwargs", "{oops"], "env_kwargs must be a JSON object"),
        (["frobnicate"], "unknown command"),
    ],
)
def test_bad_train_input_fails_fast(argv, message, caplog, capsys, tmp_path):
    argv = argv + (["--run-dir", str(tmp_path / "r")] if argv[0] == "train" else [])
    code = _no_compile(caplog, lambda: main(argv))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


def test_evaluate_errors_before_compiling(trained_run, tmp_path, caplog, capsys):
    run_dir, _, _ = trained_run
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((4, 3), np.float32))
    code = _no_compile(caplog, lambda: main(["evaluate", "--run-dir", str(run_dir), "--goals", str(bad)]))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "shape [N, 2]" in err[0]

    far = tmp_path / "far.npy"
    np.save(far, np.full((4, 2), 12.0, np.float32))
    assert main(["evaluate", "--run-dir", str(run_dir), "--goals", str(far)]) == 2
    assert "outside the goal space" in capsys.readouterr().err

    empty = tmp_path / "empty_run"
    empty.mkdir()
    (empty / "config.json").write_text(tiny_config().to_json())
    good = tmp_path / "good.npy"
    np.save(good, np.full((3, 2), 5.0, np.float32))
    code = _no_compile(caplog, lambda: main(["evaluate", "--run-dir", str(empty), "--goals", str(good)]))
    assert code == 2 and "has no checkpoint" in capsys.readouterr().err
    assert main(["evaluate", "--run-dir", str(tmp_path / "missing"), "--goals", str(good)]) == 2
    assert "no run directory" in capsys.readouterr().err


def test_evaluate_prints_json_last_line(trained_run, tmp_path, capsys):
    run_dir, _, _ = trained_run
    goals = np.array([[5.0, 5.0], [1.0, 9.0], [9.0, 2.0]], np.float32)
    path = tmp_path / "goals.npy"
    np.save(path, goals)
    assert main(["evaluate", "--run-dir", str(run_dir), "--goals", str(path)]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    out = json.loads(last)
    assert out["env"] == "nav2d" and out["n_goals"] == 3
    assert len(out["per_goal_normalized_distance"]) == 3
    np.testing.assert_allclose(np.mean(out["per_goal_normalized_distance"]), out["mean_normalized_distance"], atol=1e-4)
    # the same numbers by hand: step π_θ's deterministic policy through the env in a Python loop
    gpim, state = load_run(run_dir)
    env, sac = gpim.env, gpim.theta_sac
    starts = jax.vmap(env.reset)(jax.random.split(jax.random.split(jax.random.PRNGKey(0))[0], 3))
    img = jax.vmap(lambda v: env.render_goal(v, "image"))(goals)
    s = starts
    for _ in range(env.episode_length):
        from gpim_jax.sac import Obs

        a = sac.act(state.theta.params, Obs(state=s.obs, goal=img), None, deterministic=True)
        s = jax.vmap(env.step)(s, a)
    by_hand = np.linalg.norm(np.asarray(jax.vmap(env.goal_view)(s)) - goals, axis=-1) / 10.0
    np.testing.assert_allclose(out["per_goal_normalized_distance"], by_hand, atol=1e-4)


def test_cli_resume_continues_the_run(trained_run, tmp_path, capsys):
    import shutil

    src, cfg, _ = trained_run
    run_dir = tmp_path / "resumed"
    shutil.copytree(src, run_dir)
    _, before = load_run(run_dir)
    more = 2 * cfg.total_env_steps
    assert main(["train", "--run-dir", str(run_dir), "--resume", "--total-env-steps", str(more)]) == 0
    assert "resumed" in capsys.readouterr().out
    _, after = load_run(run_dir)
    assert int(after.env_steps) == more
    steps_done = int(after.train_steps) - int(before.train_steps)
    assert steps_done == int(before.train_steps)  # doubled the run
    # optimizer state continued (Adam's count), not restarted
    assert int(after.theta.critic_opt_state[0].count) == int(after.train_steps) * cfg.updates_per_step
    # the buffer came back too: 8 steps x 80 transitions fill all 400 slots (a fresh one would hold 320)
    assert int(before.mu_buffer.size) == 320 and int(after.mu_buffer.size) == 400


@pytest.mark.parametrize("flags, starts", [
    (["--sac.bogus", "3"], "error: Unrecognized options: --sac.bogus"),
    (["--sac.lr", "abc"], "error: Error parsing --sac.lr"),
    (["--theta-reward", "foo"], "error: invalid choice 'foo' for argument '--theta-reward'"),
])
def test_bad_flags_are_one_line_errors(capsys, tmp_path, flags, starts):
    # tyro's boxed, multi-line parse errors come out as one line, exit 2, and no run dir is made
    run_dir = tmp_path / "run"
    assert main(["train", "--env", "nav2d", "--run-dir", str(run_dir), *flags]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warp" not in ln]
    assert len(err) == 1 and err[0].startswith(starts), err
    assert not run_dir.exists()
