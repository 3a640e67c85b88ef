"""The README's quick start runs as written after its first install and prints what the README
says it prints; its figures and the documentation's are the ones the regenerate script writes;
its test and lint commands are the ones CI runs. (The documentation pages' examples run in
test_guides.py.)"""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def _stated(line: str) -> bool:
    """The README quotes this printed line (as `...`, possibly wrapped)."""
    return f"`{line}`" in " ".join(README.split())


def test_readme_quick_start_runs_and_prints_what_it_says(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the example saves its figure into the working directory
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) == 1, "the README's one example is the quick start; the others are in docs/ (test_guides.py)"
    namespace: dict = {}
    # The quick start runs alone (after the first install command).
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


def test_readme_is_short_and_links_into_the_docs():
    assert len(README.splitlines()) <= 200
    links = set(re.findall(r"\]\(((?:docs/)?[\w/.]+\.md)\)", README))
    assert {"docs/getting_started.md", "docs/guides/your_model.md", "docs/guides/tuning.md", "CHANGELOG.md"} <= links
    assert all((ROOT / link).exists() for link in links), sorted(link for link in links if not (ROOT / link).exists())
    # The site's getting-started page includes the README's quick start (not a copy).
    assert '--8<-- "README.md:quickstart"' in (ROOT / "docs" / "getting_started.md").read_text()
    assert "[start:quickstart]" in README and "[end:quickstart]" in README


def _pages_figures() -> set:
    """``docs/figures/*.png`` embedded by the README (``docs/figures/x.png``) or a docs page
    (``figures/x.png`` from docs/, ``../figures/x.png`` from a subfolder)."""
    shown = set(re.findall(r"\(docs/figures/([\w.]+\.png)\)", README))
    for page in (ROOT / "docs").rglob("*.md"):
        prefix = "" if page.parent == ROOT / "docs" else "../"
        shown |= set(re.findall(r"\(" + re.escape(prefix) + r"figures/([\w.]+\.png)\)", page.read_text()))
    return shown


def test_figures_exist_and_are_the_ones_regenerate_writes():
    embedded = _pages_figures()
    assert embedded == {p.name for p in (ROOT / "docs" / "figures").glob("*.png")}
    script = (ROOT / "docs" / "figures" / "regenerate.py").read_text()
    made_by_readme = {"course_change.png"}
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
