"""The README's Python example runs as written, and its two commands are the ones CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 2, "README has the simulate and the Monte Carlo examples"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["res"].y.shape == (3000,) and not namespace["res"].diverged
    assert len(namespace["df"]) == 10_000 and namespace["mc"].trajectories[0].u.shape == (2000,)
    assert not namespace["res3"].diverged and namespace["mc3"].params["b"].std() > 0
    assert not namespace["res_py"].diverged
    # Drive your own plant: the 10 deg course change with the rudder at its stops, as printed.
    assert namespace["law"].k == 3000 and abs(namespace["rudder_deg"]).max() <= 35.0 + 1e-12
    assert namespace["settled"] == 42.5 and namespace["course"].max() < 10.01


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)
    assert commands[0].startswith("pip install '.[plot]' && smpc-rs reproduce")
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci.splitlines(), "the README's test command, verbatim, in .ci/run"
    assert commands[2].startswith("cargo fmt --check") and commands[2] in ci.splitlines(), "the lint command too"
