"""The documentation site's structure: every gallery script is on the site and says what it
shows, the API reference documents every public name of the package, the pages the site
includes (RESULTS.md, CHANGELOG.md, the README's quick start) are included rather than
copied. (The site itself is built by ``mkdocs build --strict`` in the lint command, which
runs the gallery's scripts; the pages' examples run in test_guides.py.) The docstrings'
examples run as doctests."""

import ast
import doctest
import importlib
import re
from pathlib import Path

import pytest

import smpc_rs as sr

ROOT = Path(__file__).resolve().parents[2]
MKDOCS = (ROOT / "mkdocs.yml").read_text()
DOCS = ROOT / "docs"


def test_every_example_script_is_a_gallery_page_with_a_title_and_a_figure():
    scripts = sorted((ROOT / "examples").glob("*.py"))
    assert len(scripts) >= 6
    listed = [name for name in re.findall(r"- gallery/(\w+)\.md", MKDOCS) if name != "index"]
    assert sorted(listed) == [s.stem for s in scripts]
    for script in scripts:
        source = script.read_text()
        doc = ast.get_docstring(ast.parse(source))
        assert doc and "\n\n" in doc, f"{script.name}: a title line, a blank line, then what it shows"
        assert re.search(r'savefig\("[\w.]+\.png"', source), f"{script.name} saves its figure"
        assert "plt.show()" not in source


def _documented() -> set:
    """Names the reference pages render: ``::: smpc_rs.NAME`` and the members of a module
    rendered whole (``::: smpc_rs.MODULE``: its ``__all__``, or the listed ``members``)."""
    names = set()
    for page in (DOCS / "reference").glob("*.md"):
        text = page.read_text()
        for target, options in re.findall(r"^::: ([\w.]+)\n((?:    .*\n)*)", text, flags=re.M):
            parts = target.split(".")
            names.add(parts[1])
            obj = (
                importlib.import_module(target)
                if len(parts) == 2 and not hasattr(sr, parts[1])
                else getattr(sr, parts[1])
            )
            if isinstance(obj, type(sr)):  # a module: its public members too
                members = re.findall(r"^        - (\w+)$", options, flags=re.M) or list(obj.__all__)
                names.update(f"{parts[1]}.{m}" for m in members)
    return names


def test_the_reference_documents_every_public_name():
    documented = _documented()
    modules = {name for name in sr.__all__ if isinstance(getattr(sr, name), type(sr))}
    assert modules <= documented
    for name in set(sr.__all__) - modules - {"__version__"}:
        in_module = getattr(sr, name).__module__.split(".")[-1]
        assert name in documented or f"{in_module}.{name}" in documented, name
    for module in modules:
        for member in getattr(sr, module).__all__:
            assert f"{module}.{member}" in documented, f"{module}.{member}"


def test_the_site_includes_the_records_instead_of_copying_them():
    assert '--8<-- "benchmarks/RESULTS.md"' in (DOCS / "benchmarks.md").read_text()
    assert (DOCS / "changelog.md").read_text().strip() == '--8<-- "CHANGELOG.md"'
    # the gallery pages are made at build time, from examples/, not committed
    assert [p.name for p in (DOCS / "gallery").iterdir()] == ["index.md"]
    assert "<!-- gallery -->" in (DOCS / "gallery" / "index.md").read_text()
    for hook in re.findall(r"^  - (docs/hooks/\w+\.py)", MKDOCS, flags=re.M):
        assert (ROOT / hook).exists(), hook


def test_the_docs_extra_is_in_the_test_extra():
    pyproject = (ROOT / "pyproject.toml").read_text()
    extras = dict(re.findall(r"^(\w+) = \[(.*)\]$", pyproject, flags=re.M))
    docs = {req.strip().strip('"') for req in extras["docs"].split(",")}
    test = {req.strip().strip('"') for req in extras["test"].split(",")}
    assert docs <= test and any(req.startswith("mkdocs>=") for req in docs)


#: The modules whose docstrings carry examples (numpydoc ``Examples`` sections), run as doctests.
DOCTESTED = (
    "analysis",
    "surface",
    "_simulate",
    "statespace",
    "_expression",
    "tuning",
    "models",
    "disturbance",
    "uncertainty",
    "zero_dynamics",
    "baselines",
    "interop.control",
)


@pytest.mark.parametrize("name", DOCTESTED)
def test_docstring_examples_run_as_written(name, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    module = importlib.import_module(f"smpc_rs.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0, result
