"""The guides in docs/guides/ run as written: each Python block on its own (self-contained),
each printed line quoted in the guide (as `...`, possibly wrapped, or in a plain code block),
and each figure the guide shows written by its own code under the same name."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GUIDES = sorted((ROOT / "docs" / "guides").glob("*.md"))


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


def test_there_are_guides():
    assert [g.name for g in GUIDES] == ["your_model.md"]


@pytest.mark.parametrize("guide", GUIDES, ids=lambda p: p.name)
def test_guide_blocks_run_and_print_what_the_guide_says(guide, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    text = guide.read_text()
    blocks = _blocks(text)
    assert blocks
    for i, block in enumerate(blocks):
        exec(compile(block, f"{guide.name} block {i}", "exec"), {})  # each block alone
        printed = [line for line in capsys.readouterr().out.splitlines() if line.strip()]
        assert printed, f"block {i} prints nothing to check"
        missing = [line for line in printed if not _quoted(text, line)]
        assert not missing, (i, missing)
    shown = re.findall(r"\]\(figures/([\w.]+\.png)\)", text)
    for name in shown:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG", name
        assert (guide.parent / "figures" / name).exists(), name
