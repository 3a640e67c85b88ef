"""mkdocs hook: the command-line reference shows ``smpc-rs COMMAND --help`` as the installed
CLI prints it at build time (so the page cannot drift from the parser)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from typing import Any

from mkdocs.exceptions import PluginError

MARKER = re.compile(r"<!-- help: ?([\w-]*) -->")


def _help(command: str) -> str:
    args = [sys.executable, "-m", "smpc_rs.apps.cli", *([command] if command else []), "--help"]
    done = subprocess.run(args, capture_output=True, text=True, env={**os.environ, "COLUMNS": "100"})
    if done.returncode != 0:
        raise PluginError(f"cli reference: {' '.join(args[2:])} failed:\n{done.stderr}")
    return f"```text\n{done.stdout.rstrip()}\n```"


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    if page.file.src_uri != "reference/cli.md":
        return markdown
    return MARKER.sub(lambda m: _help(m.group(1)), markdown)
