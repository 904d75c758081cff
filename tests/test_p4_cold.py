"""benchmarks/p4_cold.py: P4 over rows that each compile cold in their own process. The child is
benchmarks.gpu, so its command line is checked against benchmarks.gpu's own parser. The
aggregation runs on stand-in results (no compile), and the child runner on tiny Python processes."""

import json
import sys

import pytest

from benchmarks import p4_cold
from benchmarks.gpu import parse_args as gpu_parse_args


def test_row_command_is_one_gpim_row_of_benchmarks_gpu(tmp_path):
    out = str(tmp_path / "r.json")
    cmd = p4_cold.row_command(1024, "image", out, ["--xla-defaults"])
    assert cmd[:3] == [sys.executable, "-m", "benchmarks.gpu"]
    s = gpu_parse_args([a for a in cmd[3:] if a != "--xla-defaults"])  # (main() strips it before parsing)
    assert (s.envs, s.goal_modes, s.parts, s.gpim_calls, s.out) == ((1024,), ("image",), ("gpim",), 2, out)
    assert cmd[-1] == "--xla-defaults"


def _fake_results(compile_s):
    """A runner standing in for the child processes: row (n, mode) 'compiles' in compile_s[(n, mode)]
    seconds (None: the row fails); every call is recorded."""
    calls = []

    def runner(cmd, out):
        n, mode = int(cmd[cmd.index("--envs") + 1]), cmd[cmd.index("--goal-modes") + 1]
        calls.append((n, mode, out))
        total = compile_s[(n, mode)]
        row = ({"ok": False, "error": "boom"} if total is None else
               {"ok": True, "lower_s": 5.0, "compile_s": total - 5.0, "compile_total_s": total,
                "steady_call_s": 1.5, "env_steps_per_s": 1000.0})
        return {"rows": {f"gpim_{mode}/{n}": row}, "device": {"device_kind": "NVIDIA H200", "host_cpu_model": "X"}}
    return runner, calls


def test_p4_is_the_worst_cold_row_and_fails_above_30_s():
    times = {(128, "state"): 24.8, (128, "image"): 34.1, (1024, "state"): 28.0, (1024, "image"): 29.9}
    runner, calls = _fake_results(times)
    probes = iter([0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2])
    seen = []  # the summary after each row (what the CLI writes to its JSON)
    s = p4_cold.run_rows((128, 1024), ("state", "image"), 2, runner=runner, probe=lambda: next(probes), log=lambda m: None,
                         on_row=seen.append)
    assert [x["rows_ok"] for x in seen] == list(range(1, 9)) and seen[-1] == s
    assert seen[0]["P4"] == 24.8 and seen[1]["P4"] == 34.1
    # every (repeat, N, mode) row in its own run, in order, each with its own output file
    assert [(n, m) for n, m, _ in calls] == [(128, "state"), (128, "image"), (1024, "state"), (1024, "image")] * 2
    assert len({o for _, _, o in calls}) == 8
    assert [r["probe_s"] for r in s["rows"]] == [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
    assert s["P4"] == 34.1 and s["P4_row"] == "gpim_image/128" and s["P4_pass"] is False
    assert s["above_target"] == 2 and s["rows_ok"] == 8 and s["rows_failed"] == 0
    assert s["min_s"] == 24.8 and s["mean_s"] == pytest.approx(sum(times.values()) / 4)
    assert s["rows"][1]["xla_s"] == pytest.approx(29.1)
    assert "FAIL" in p4_cold.format_summary(s) and "NVIDIA H200" in p4_cold.format_summary(s)


def test_all_rows_under_30_s_pass_but_a_failed_row_does_not():
    ok = {(2048, "state"): 28.1, (2048, "image"): 29.4}
    s = p4_cold.run_rows((2048,), ("state", "image"), 1, runner=_fake_results(ok)[0], probe=lambda: 0.5, log=lambda m: None)
    assert s["P4"] == 29.4 and s["P4_pass"] is True and s["above_target"] == 0
    broken = {(2048, "state"): 28.1, (2048, "image"): None}
    s = p4_cold.run_rows((2048,), ("state", "image"), 1, runner=_fake_results(broken)[0], probe=lambda: 0.5, log=lambda m: None)
    assert s["P4"] == 28.1 and s["rows_failed"] == 1 and s["P4_pass"] is False
    assert s["rows"][1]["error"] == "boom"


def test_run_child_reads_its_json_and_reports_a_missing_one_or_a_timeout(tmp_path):
    out = str(tmp_path / "c.json")
    write = f"import json; json.dump({{'rows': {{}}, 'device': {{}}}}, open({out!r}, 'w'))"
    assert p4_cold.run_child([sys.executable, "-c", write], out, 60) == {"rows": {}, "device": {}}
    missing = p4_cold.run_child([sys.executable, "-c", "print('no json'); raise SystemExit(3)"], str(tmp_path / "m.json"), 60)
    assert missing["error"].startswith("rc 3") and "no json" in missing["error"]
    slow = p4_cold.run_child([sys.executable, "-c", "import time; time.sleep(30)"], str(tmp_path / "s.json"), 0.5)
    assert slow["error"].startswith("timed out")
    assert p4_cold.row_record(missing, 4, "state", 0, 0.5)["error"].startswith("rc 3")
    late = str(tmp_path / "late.json")  # the row's JSON written, then the process hangs past the limit
    hang = f"import json, time; json.dump({{'rows': {{'x': 1}}}}, open({late!r}, 'w')); time.sleep(30)"
    assert p4_cold.run_child([sys.executable, "-c", hang], late, 2.0) == {"rows": {"x": 1}}
    bad = str(tmp_path / "bad.json")
    torn = p4_cold.run_child([sys.executable, "-c", f"open({bad!r}, 'w').write('{{\"rows\": ')"], bad, 60)
    assert "unreadable JSON" in torn["error"]


@pytest.mark.parametrize("argv, msg", [
    (["--envs", "0"], "positive integers"),
    (["--envs", "a,b"], "positive integers"),
    (["--goal-modes", "pixels"], "unknown goal mode pixels"),
    (["--repeat", "0"], "--repeat must be >= 1"),
    (["--", "--out", "x.json"], "must not set --out"),
    (["--", "--xla-defaults", "--envs=16"], "must not set --out"),
])
def test_bad_input_is_one_line_error_before_any_run(argv, msg, capsys):
    with pytest.raises(SystemExit):
        p4_cold.parse_args(argv)
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert msg in err


def test_args_after_the_separator_go_to_every_row():
    a = p4_cold.parse_args(["--envs", "128,2048", "--goal-modes", "state_flat", "--", "--xla-defaults"])
    assert a.envs == (128, 2048) and a.goal_modes == ("state_flat",) and a.extra == ["--xla-defaults"]
    assert json.loads(json.dumps(p4_cold.summarize([])))["rows_ok"] == 0


def test_main_writes_the_json_after_every_row(tmp_path, monkeypatch, capsys):
    runner, calls = _fake_results({(8, "state"): 21.0, (8, "image"): 31.0})
    out = tmp_path / "p4.json"
    written = []

    def child(cmd, path, timeout_s):
        if out.exists():
            written.append(json.loads(out.read_text())["rows_ok"])
        return runner(cmd, path)

    monkeypatch.setattr(p4_cold, "run_child", child)
    monkeypatch.setattr(p4_cold, "cpu_probe", lambda: 0.5)
    s = p4_cold.main(["--envs", "8", "--out", str(out), "--", "--xla-defaults"])
    assert written == [1]  # the first row's figures were on disk before the second row ran
    assert [r["probe_s"] for r in s["rows"]] == [0.5, 0.5]
    on_disk = json.loads(out.read_text())
    assert on_disk["P4"] == s["P4"] == 31.0 and on_disk["P4_pass"] is False
    assert on_disk["command"].endswith("-- --xla-defaults") and all(c[2] != str(out) for c in calls)
    assert "FAIL" in capsys.readouterr().out
