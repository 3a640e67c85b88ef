"""The README's Python examples run as written after its first install and print what it says
they print; its figures are the ones the regenerate script writes; its test and lint commands
are the ones CI runs."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def _stated(line: str) -> bool:
    """The README quotes this printed line (as `...`, possibly wrapped)."""
    return f"`{line}`" in " ".join(README.split())


def test_readme_python_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the examples save their figures into the working directory
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 4, "README has the quick start, the paper's, the Monte Carlo and the plant examples"
    namespace: dict = {}

    # The quick start comes first and runs alone (after the first install command).
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    quick, rudder = namespace["res"], namespace["rudder"]
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 3 and all(_stated(line) for line in printed), printed
    assert abs(np.degrees(quick.y[-1]) - 10.0) < 0.01 and np.max(np.abs(quick.u)) == rudder
    # at rest on the new course the rudder cancels the wind: K delta = K d
    assert abs(quick.u[-1] - quick.d[-1]) < 1e-4 and np.degrees(quick.d[-1]) == 2.0
    fig = namespace["fig"]
    assert [ax.get_ylabel() for ax in fig.axes] == ["course ψ [deg]", "rudder δ [deg]", "sliding variable s [deg]"]
    assert (tmp_path / "course_change.png").read_bytes()[:4] == b"\x89PNG"

    # The paper's example says the 0.5 rad/s initial yaw rate and prints what it states.
    assert "initial yaw rate of 0.5 rad/s" in blocks[1] and (0.0 - -0.05) / 0.1 == 0.5
    exec(compile(blocks[1], "README.md", "exec"), namespace)
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 3 and all(_stated(line) for line in printed), printed
    assert namespace["res"].y.shape == (3000,) and not namespace["res"].diverged
    assert np.max(np.abs(namespace["res"].u)) > 1e4 and np.max(np.abs(namespace["bounded"].u)) == rudder

    for block in blocks[2:]:
        exec(compile(block, "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert "MonteCarloResult" in out and "param_K" in out and (tmp_path / "monte_carlo.png").exists()
    assert len(namespace["df"]) == 10_000 and namespace["mc"].trajectories[0].u.shape == (2000,)
    assert "T" not in namespace["df"].columns and "param_T" in namespace["df"].columns
    assert not namespace["res3"].diverged and namespace["mc3"].params["b"].std() > 0
    assert not namespace["res_py"].diverged and "SimulationResult(steps: 200" in out
    # Drive your own plant: the 10 deg course change with the rudder at its stops, as printed.
    assert namespace["law"].k == 3000 and abs(namespace["rudder_deg"]).max() <= 35.0 + 1e-12
    assert namespace["settled"] == 70.9 and namespace["course"].max() < 10.01
    # Studies larger than one machine: a sweep in chunks on a spawned process pool is sr.sweep.
    assert namespace["same_as_sweep"] is True and len(namespace["spread"].results[0].metrics["rms_error"]) == 500


def test_readme_figures_exist_and_are_the_ones_regenerate_writes():
    embedded = set(re.findall(r"\(docs/figures/([\w.]+\.png)\)", README))
    assert embedded == {p.name for p in (ROOT / "docs" / "figures").glob("*.png")}
    script = (ROOT / "docs" / "figures" / "regenerate.py").read_text()
    made_by_readme = {"course_change.png", "monte_carlo.png"}
    assert made_by_readme <= {name for name in embedded if f'savefig("{name}")' in README}
    for name in embedded - made_by_readme:
        assert f'"{name}"' in script, name
    assert "python docs/figures/regenerate.py" in README


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, flags=re.S)
    assert commands[0].startswith("pip install '.[all]' && smpc-rs reproduce"), "one install for every example"
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci.splitlines(), "the README's test command, verbatim, in .ci/run"
    assert commands[2].startswith("cargo fmt --check") and commands[2] in ci.splitlines(), "the lint command too"
