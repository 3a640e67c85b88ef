"""mkdocs hook: the examples gallery, made from the scripts in ``examples/`` at build time.

Each ``examples/NAME.py`` runs in a fresh directory (``MPLBACKEND=Agg``); its page
``gallery/NAME.md`` shows the module docstring (first line the title), the figures the
script saved there, what it printed and its source. A script that fails fails the build,
so the figures on the site are always the output of the scripts as committed.
``docs/gallery/index.md`` lists the pages where it says ``<!-- gallery -->``.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
MARKER = "<!-- gallery -->"
#: A gallery script is meant to take a few seconds; this is the limit before the build fails.
TIMEOUT_S = 120


@dataclass
class Example:
    name: str
    title: str
    description: str
    source: str
    output: str = ""
    seconds: float = 0.0
    figures: list[Path] = field(default_factory=list)


_work: list[tempfile.TemporaryDirectory] = []
_examples: list[Example] = []


def _parse(script: Path) -> Example:
    text = script.read_text()
    tree = ast.parse(text)
    doc = ast.get_docstring(tree)
    if not doc:
        raise PluginError(f"{script}: a gallery script starts with a docstring (its title, then what it shows)")
    title, _, description = doc.partition("\n")
    body = tree.body[0]
    # The source below the docstring: the page already shows the docstring as prose.
    source = "\n".join(text.splitlines()[body.end_lineno :]).strip("\n")
    return Example(script.stem, title.strip(), description.strip(), source)


def _run(script: Path, example: Example) -> None:
    tmp = tempfile.TemporaryDirectory(prefix=f"gallery-{script.stem}-")
    _work.append(tmp)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, str(script)], cwd=tmp.name, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
        )
    except subprocess.TimeoutExpired as e:
        raise PluginError(f"gallery: {script.name} took longer than {TIMEOUT_S} s") from e
    example.seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise PluginError(f"gallery: {script.name} failed (exit {done.returncode}):\n{done.stderr}")
    example.output = done.stdout.rstrip()
    example.figures = sorted(Path(tmp.name).glob("*.png"))


def _page(e: Example) -> str:
    parts = [f"# {e.title}", "", e.description, ""]
    parts += [f"![{e.title}: {png.stem}]({e.name}-{png.name})\n" for png in e.figures]
    if e.output:
        parts += ["It prints:", "", "```text", e.output, "```", ""]
    parts += [
        f"The script, `python examples/{e.name}.py` (run for this page: {e.seconds:.1f} s):",
        "",
        "```python",
        e.source,
        "```",
        "",
    ]
    return "\n".join(parts)


def on_files(files: Files, config: Any) -> Files:
    _examples.clear()
    for script in sorted(EXAMPLES.glob("*.py")):
        example = _parse(script)
        _run(script, example)
        _examples.append(example)
        files.append(File.generated(config, f"gallery/{example.name}.md", content=_page(example)))
        for png in example.figures:
            files.append(File.generated(config, f"gallery/{example.name}-{png.name}", abs_src_path=str(png)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    if page.file.src_uri != "gallery/index.md":
        return markdown
    if MARKER not in markdown:
        raise PluginError(f"gallery/index.md: no {MARKER} to list the examples at")
    rows = ["| example | what it shows |", "|---|---|"]
    order = _nav_order(config["nav"])
    for e in sorted(_examples, key=lambda e: order.index(f"gallery/{e.name}.md")):
        summary = " ".join(e.description.split("\n\n")[0].split())
        rows.append(f"| [{e.title}]({e.name}.md) | {summary} |")
    return markdown.replace(MARKER, "\n".join(rows))


def _nav_order(nav: Any) -> list[str]:
    """The pages of the nav in order (the gallery index lists the examples as the nav does)."""
    if isinstance(nav, str):
        return [nav]
    items = nav.values() if isinstance(nav, dict) else nav
    return [page for item in items for page in _nav_order(item)]


def on_nav(nav: Any, config: Any, files: Files) -> Any:
    listed = _nav_order(config["nav"])
    missing = [e.name for e in _examples if f"gallery/{e.name}.md" not in listed]
    if missing:
        raise PluginError(f"gallery: examples/{missing[0]}.py has no entry gallery/{missing[0]}.md in mkdocs.yml's nav")
    return nav


def on_post_build(config: Any) -> None:
    while _work:
        _work.pop().cleanup()
