"""The experiment and benchmark scripts refuse bad JSON and unknown config fields with a one-line
argparse error (exit 2) before anything trains or compiles, and before their output folder exists."""

import importlib

import pytest

BAD_JSON = '{"seed": 1'  # no closing brace
UNKNOWN = '{"sedd": 1}'

# (module, argv builder(out, overrides)) — every script that takes a JSON --overrides/--common
SCRIPTS = {
    "experiments.colour_shape": lambda out, o: ["--out", out, "--overrides", o],
    "experiments.ablation": lambda out, o: ["--out", out, "--overrides", o],
    "experiments.push": lambda out, o: ["--runs", out, "--out", out, "--overrides", o],
    "experiments.mujoco": lambda out, o: ["--env", "nav2d", "--out", out, "--overrides", o],
    "experiments.fourrooms": lambda out, o: ["--out", out, "--results", out, "--overrides", o],
    "experiments.sweep": lambda out, o: ["--out", out, "--common", o, "--variant", "a", "{}"],
    "benchmarks.compile_profile": lambda out, o: ["--env", "nav2d", "--overrides", o],
}


@pytest.mark.parametrize("text,expect", [(BAD_JSON, "must be a JSON object"), (UNKNOWN, "unknown config field 'sedd'"),
                                         ("[1, 2]", "must be a JSON object")])
@pytest.mark.parametrize("module", sorted(SCRIPTS))
def test_bad_overrides_one_line_error(module, text, expect, tmp_path, capsys):
    out = tmp_path / "out"
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as e:
        main(SCRIPTS[module](str(out), text))
    assert e.value.code == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert "error:" in last and expect in last, err
    assert "Traceback" not in err
    assert not out.exists(), "the output folder is made only after the arguments are checked"


def test_sweep_checks_every_variant_before_training(tmp_path, capsys):
    """A bad second variant stops the sweep before the first one trains (no hours lost)."""
    from experiments import sweep

    out = tmp_path / "sw"
    with pytest.raises(SystemExit) as e:
        sweep.main(["--out", str(out), "--variant", "ok", '{"num_skills": 4}', "--variant", "bad", '{"sac.lrr": 1}'])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "unknown" in err and "lrr" in err, err
    assert not out.exists()


def test_fourrooms_rejects_unknown_run_name(tmp_path, capsys):
    from experiments import fourrooms

    with pytest.raises(SystemExit) as e:
        fourrooms.main(["--out", str(tmp_path / "fr"), "--runs", "all,hold"])
    assert e.value.code == 2 and "unknown --runs ['hold']" in capsys.readouterr().err
