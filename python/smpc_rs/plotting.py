"""Figures of the paper's Example 1 (matplotlib is the optional ``plot`` extra)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._simulate import SimulationResult
from .example import TS, Example1Run

__all__ = ["MissingPlotDependency", "require_matplotlib", "plot_example1"]


class MissingPlotDependency(ImportError):
    """matplotlib is not installed."""


def require_matplotlib() -> Any:
    """Imports matplotlib with a headless backend, or says how to get it."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise MissingPlotDependency(
            "plots need matplotlib, which is an optional extra: pip install 'smpc_rs[plot]' (or pip install matplotlib)"
        ) from exc
    return plt


# (file name, figure title, y label, series getter) for the paper's three figures.
_FIGURES = (
    ("fig1_course.png", "Fig. 1  Course angle psi(k) and reference course psi_d(k)", "course [rad]", None),
    ("fig2_rudder.png", "Fig. 2  Rudder angle delta(k)", "rudder [rad]", "u"),
    ("fig3_sliding.png", "Fig. 3  Sliding variable s(k)", "s(k)", "s"),
)


def plot_example1(runs: Sequence[Example1Run], results: Sequence[SimulationResult], out_dir: Path) -> list[Path]:
    """Writes the paper's three figures, one panel per run, and returns their paths."""
    plt = require_matplotlib()
    paths = []
    for file_name, title, ylabel, series in _FIGURES:
        fig, axes = plt.subplots(len(runs), 1, figsize=(9, 3.2 * len(runs)), squeeze=False)
        for ax, run, res in zip(axes[:, 0], runs, results):
            t = np.arange(res.steps) * TS
            if series is None:
                ax.plot(t, res.y_ref, "k--", lw=1.2, label="reference psi_d")
                ax.plot(t, res.y, "C0", lw=1.0, label="course psi")
                ax.legend(loc="best", fontsize=8)
            else:
                values = getattr(res, series)
                ax.plot(t, values, "C1" if series == "u" else "C2", lw=0.8)
                if series == "u" and np.nanmax(np.abs(values)) > 100.0:
                    # The exact law's first steps are 4 orders above the rest: log-like scale.
                    ax.set_yscale("symlog", linthresh=1.0)
                if series == "u":
                    ax.text(
                        0.99,
                        0.95,
                        f"max |delta| = {np.nanmax(np.abs(values)):.3g} rad",
                        transform=ax.transAxes,
                        ha="right",
                        va="top",
                        fontsize=8,
                    )
            ax.set_title("\n".join([run.title, *textwrap.wrap(run.caption(), 120)]), fontsize=8)
            ax.set_xlabel("t = k ts [s]")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        path = out_dir / file_name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths
