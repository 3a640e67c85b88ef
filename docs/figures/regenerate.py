"""Writes the figures of ``docs/figures/`` (the README's and the documentation pages') into
this directory:

    python docs/figures/regenerate.py

The CLI figures come from the CLI commands the pages give (``reproduce``, ``compare``,
``stability-map``, ``sweep examples/sweep_ship.toml``), the tuning guide's Pareto front from
``benchmarks/tune_example1.py``; the quick start's from running the README's example here,
as a reader would. (The guides' own figures: docs/guides/regenerate.py;
the gallery's are made when the site is built.)
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
#: The CLI's files the README embeds or links, by the command that writes them.
CLI_FIGURES = {
    "reproduce": ["fig1_course.png", "fig2_rudder.png", "fig3_sliding.png"],
    "compare": ["compare_1.png", "compare_2.png"],
}


def smpc_rs(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "smpc_rs.apps.cli", *args], check=True)


def main() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    with tempfile.TemporaryDirectory() as tmp:
        for command, names in CLI_FIGURES.items():
            smpc_rs(command, "--out", f"{tmp}/{command}")
            for name in names:
                shutil.copy(f"{tmp}/{command}/{name}", HERE / name)
        smpc_rs("sweep", str(ROOT / "examples" / "sweep_ship.toml"), "--out", f"{tmp}/ship_sweep")
        shutil.copy(f"{tmp}/ship_sweep_aggregate.png", HERE / "ship_sweep_aggregate.png")
    smpc_rs("stability-map", "--out", str(HERE / "stability_map.png"))
    # The tuning guide's Example 1 front: the benchmark at the size benchmarks/RESULTS.md gives (about a minute).
    example1 = [str(ROOT / "benchmarks" / "tune_example1.py"), "--trials", "2000", "--runs", "500"]
    subprocess.run([sys.executable, *example1, "--out", str(HERE / "tune_example1_pareto.png")], check=True)
    # The README's quick start saves course_change.png into the working directory.
    os.chdir(HERE)
    namespace: dict = {}
    for block in re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S):
        exec(compile(block, "README.md", "exec"), namespace)
    print(f"wrote the README's and the pages' figures into {HERE}")


if __name__ == "__main__":
    main()
