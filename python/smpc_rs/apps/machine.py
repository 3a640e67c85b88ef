"""The machine a figure was measured on: the CPU's model name and the vector extensions
the builds choose from (every timing the applications print carries it)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

__all__ = ["cpu_model", "cpu_flags", "describe"]


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    for line in _cpuinfo().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine() or "unknown CPU"


def cpu_flags() -> str:
    """Which of AVX2, AVX-512F and FMA the CPU has (the engine's builds), comma-separated."""
    text = _cpuinfo()
    if "flags" not in text:
        return ""
    have = set(text.split("flags", 1)[1].split("\n", 1)[0].split())
    return ", ".join(f for f in ("avx2", "avx512f", "fma") if f in have)


def describe() -> str:
    """``"<model> (<flags>), <n> cores"``, for a line under a measured table."""
    flags = cpu_flags()
    return f"{cpu_model()}{f' ({flags})' if flags else ''}, {os.cpu_count()} cores"
