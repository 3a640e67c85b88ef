"""Running a snippet in a fresh interpreter, for the tests of what could kill or hang one."""

import subprocess
import sys
import textwrap


def run_child(code: str, timeout: float = 120.0) -> str:
    """Runs `code` in a fresh interpreter; fails unless it exits normally. Its stdout."""
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, f"child exited with {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout
