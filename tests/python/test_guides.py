"""The documentation's pages with examples (docs/guides/ and docs/getting_started.md) run as
written: each Python block on its own (self-contained, run as a script's ``__main__``), each
printed line quoted in the page (as `...`, possibly wrapped, or in a plain code block), each
figure the page shows written by its own code under the same name, and what the examples
compute is what the page says about it."""

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GUIDES = sorted((ROOT / "docs" / "guides").glob("*.md")) + [ROOT / "docs" / "getting_started.md"]


def _quoted(text: str, line: str) -> bool:
    """``line`` is quoted in ``text``: inside backticks (wrapping folded) or on a line of a
    plain (non-Python) code block."""
    folded = " ".join(text.split())
    plain = [body for lang, body in _fenced(text) if not lang]
    return f"`{' '.join(line.split())}`" in folded or any(line in block.splitlines() for block in plain)


def _fenced(text: str) -> list:
    """``(language, body)`` of each fenced code block, in order."""
    return re.findall(r"```(\w*)\n(.*?)```", text, flags=re.S)


def _blocks(text: str) -> list:
    return [body for lang, body in _fenced(text) if lang == "python"]


def _expanded(text: str) -> str:
    """``text`` as the site renders it: a ``--8<-- "FILE:NAME"`` line (pymdownx.snippets)
    replaced by the lines between FILE's ``[start:NAME]`` and ``[end:NAME]`` markers."""

    def section(m: re.Match) -> str:
        source = (ROOT / m.group(1)).read_text()
        found = re.search(rf"\[start:{m.group(2)}\][^\n]*\n(.*?)\n[^\n]*\[end:{m.group(2)}\]", source, flags=re.S)
        assert found, m.group(0)
        return found.group(1)

    return re.sub(r'^--8<-- "([\w./]+):(\w+)"$', section, text, flags=re.M)


#: The pages whose examples run here: the guides with Python blocks, and getting started.
EXAMPLES = [page for page in GUIDES if _blocks(_expanded(page.read_text()))]


def test_there_are_guides():
    names = [g.name for g in EXAMPLES]
    assert names == [
        "actuators.md",
        "distributed.md",
        "monte_carlo.md",
        "normal_form.md",
        "offset_free.md",
        "real_sensors.md",
        "step_api.md",
        "theory_checks.md",
        "tuning.md",
        "your_model.md",
        "getting_started.md",
    ]
    # every guide is on the site (mkdocs.yml's nav)
    nav = (ROOT / "mkdocs.yml").read_text()
    assert all(f"guides/{g.name}" in nav for g in GUIDES[:-1]) and "getting_started.md" in nav


def _getting_started(ns: list) -> None:
    paper = ns[1]  # after the README's quick start
    assert "initial yaw rate of 0.5 rad/s" in paper["__block__"] and (0.0 - -0.05) / 0.1 == 0.5
    assert paper["res"].y.shape == (3000,) and not paper["res"].diverged
    assert np.max(np.abs(paper["res"].u)) > 1e4 and np.max(np.abs(paper["bounded"].u)) == paper["rudder"]


def _monte_carlo(ns: list) -> None:
    df, mc = ns[0]["df"], ns[0]["mc"]
    assert len(df) == 10_000 and mc.trajectories[0].u.shape == (2000,)
    assert "T" not in df.columns and "param_T" in df.columns
    assert abs(df["param_K"].max() / 0.063 - 1) <= 0.2 and df["param_K"].std() > 0
    sw = ns[1]["sw"]
    assert len(sw.points) == 6 and all(len(r.metrics["rms_error"]) == 200 for r in sw.results)


def _normal_form(ns: list) -> None:
    assert not ns[0]["res3"].diverged and ns[0]["mc3"].params["b"].std() > 0
    assert not ns[0]["res_py"].diverged


def _step_api(ns: list) -> None:
    # the 10 deg course change with the rudder at its stops, as printed
    loop = ns[0]
    assert loop["law"].k == 3000 and abs(loop["rudder_deg"]).max() <= 35.0 + 1e-12
    assert loop["settled"] == 70.9 and loop["course"].max() < 10.01


def _distributed(ns: list) -> None:
    # a sweep in chunks on a spawned process pool is sr.sweep
    assert ns[0]["same_as_sweep"] is True and len(ns[0]["spread"].results[0].metrics["rms_error"]) == 500


def _actuators(ns: list) -> None:
    s2 = ns[0]["s2"]
    assert np.all(np.abs(s2.u) <= np.radians(35) + 1e-12)
    assert np.max(np.abs(np.diff(s2.u))) <= np.radians(2.32) * (1 + 1e-12)


#: What a page's examples compute, beyond what they print: the namespaces of its blocks, in order.
CHECKS = {
    "getting_started.md": _getting_started,
    "monte_carlo.md": _monte_carlo,
    "normal_form.md": _normal_form,
    "step_api.md": _step_api,
    "distributed.md": _distributed,
    "actuators.md": _actuators,
}


@pytest.mark.parametrize("guide", EXAMPLES, ids=lambda p: p.name)
def test_guide_blocks_run_and_print_what_the_guide_says(guide, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    text = _expanded(guide.read_text())
    blocks = _blocks(text)
    assert blocks
    namespaces = []
    for i, block in enumerate(blocks):
        namespace = {"__name__": "__main__", "__block__": block}  # each block alone, as a script
        exec(compile(block, f"{guide.name} block {i}", "exec"), namespace)
        namespaces.append(namespace)
        printed = [line for line in capsys.readouterr().out.splitlines() if line.strip()]
        assert printed, f"block {i} prints nothing to check"
        missing = [line for line in printed if not _quoted(text, line)]
        assert not missing, (i, missing)
    shown = re.findall(r"\]\(figures/([\w.]+\.png)\)", text)
    for name in shown:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG", name
        assert (guide.parent / "figures" / name).exists(), name
    if guide.name in CHECKS:
        CHECKS[guide.name](namespaces)
