import re
from pathlib import Path


def test_readme_reuse_snippet_runs():
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text.split("## Reuse the pure functions", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert int(ns["state"].env_steps) == 3 * 2 * 8 * 20
    assert int(ns["sac_state"].steps) == 1
    assert ns["states"].train_steps.tolist() == [1, 1, 1]
