"""Writes the figures the guides show into docs/guides/figures/ by running each guide's
Python blocks there, as a reader would:

    python docs/guides/regenerate.py
"""

from __future__ import annotations

import os
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    out = HERE / "figures"
    out.mkdir(exist_ok=True)
    os.chdir(out)
    for guide in sorted(HERE.glob("*.md")):
        for i, block in enumerate(re.findall(r"```python\n(.*?)```", guide.read_text(), flags=re.S)):
            exec(compile(block, f"{guide.name} block {i}", "exec"), {})


if __name__ == "__main__":
    main()
