"""The hand-written stub of the compiled module matches the module (mypy.stubtest)."""

import subprocess
import sys
from pathlib import Path

import smpc_rs


def test_core_stub_matches_the_extension():
    package = Path(smpc_rs.__file__).parent
    assert (package / "_core.pyi").is_file() and (package / "py.typed").is_file(), "stub not installed"
    proc = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "smpc_rs._core"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
