"""The paper's Example 1 as three report-ready figures (``smpc-rs reproduce``): course,
rudder and sliding variable, one row per run, the whole run on the left and where the
action is on the right, angles in degrees (the CSV files keep radians), the rudder stops
drawn, every setting in the footnote."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._simulate import SimulationResult
from ..plotting import Plot, caption, draw_bounds, new_figure, symlog_beyond, time_axis
from .example import LAM, RUDDER_LIMIT, SETTLE_BAND, Example1Run, settings

__all__ = ["FIGURES", "example1_figures", "plot_example1"]

#: File name and title of the paper's three figures, by the signal they show.
FIGURES = {
    "course": ("fig1_course.png", "Fig. 1  Course ψ(k) and reference course ψ_d(k)"),
    "rudder": ("fig2_rudder.png", "Fig. 2  Rudder angle δ(k)"),
    "sliding": (
        "fig3_sliding.png",
        f"Fig. 3  Sliding variable s(k) = ỹ(k+1) {'-' if LAM[0] < 0 else '+'} {abs(LAM[0]):g} ỹ(k),  ỹ = ψ - ψ_d",
    ),
}
_STOPS = math.degrees(RUDDER_LIMIT)


def zoom_window(run: Example1Run, res: SimulationResult) -> tuple[float, float, str]:
    """The time window ``[t0, t1]`` [s] drawn enlarged, and its panel title: the run's first
    ``run.zoom`` seconds, or from shortly before it settles inside ``SETTLE_BAND`` to the end."""
    ts = res.ts or 1.0
    end = (res.steps - 1) * ts
    if run.zoom is not None:
        return 0.0, min(run.zoom, end), f"first {min(run.zoom, end):g} s"
    settled = res.settling_step(SETTLE_BAND)
    if settled is None or settled == 0:
        return 0.7 * end, end, "last 30 % of the run"
    t0 = max(0.0, settled * ts - 0.1 * end)
    return t0, end, f"{t0:.0f} s to the end\n(inside ±{math.degrees(SETTLE_BAND):.2f}° from {settled * ts:.0f} s)"


def _draw(ax: Any, signal: str, t: np.ndarray, res: SimulationResult, run: Example1Run, window: slice) -> None:
    if signal == "course":
        ax.plot(t[window], np.degrees(res.y_ref[window]), "k--", lw=1.2, label="reference ψ_d")
        ax.plot(t[window], np.degrees(res.y[window]), "C0", lw=1.2, label="course ψ")
        ax.set_ylabel("course [deg]")
    elif signal == "rudder":
        delta = np.degrees(res.u[window])
        ax.plot(t[window], delta, "C1", lw=0.8, label="rudder δ")
        enforced = res.u_max is not None
        draw_bounds(ax, -_STOPS, _STOPS, f"rudder stops ±{_STOPS:.0f}°" + ("" if enforced else " (not enforced)"))
        ax.set_ylabel("rudder δ [deg]")
        if np.nanmax(np.abs(res.u)) > 10 * RUDDER_LIMIT:
            symlog_beyond(ax, _STOPS, float(np.nanmax(np.abs(np.degrees(res.u)))))
    else:
        ax.plot(t[window], np.degrees(res.s[window]), "C2", lw=0.9, label="s")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel("sliding variable s [deg]")
    ax.set_xlabel("time t [s]")
    ax.grid(True, alpha=0.3)


def example1_figures(runs: Sequence[Example1Run], results: Sequence[SimulationResult]) -> dict[str, Plot]:
    """The three figures, by signal (``"course"``, ``"rudder"``, ``"sliding"``), not yet written."""
    figures = {}
    for signal, (_, title) in FIGURES.items():
        fig, axes = new_figure(len(runs), 2, (11.0, 3.3 * len(runs) + 1.0), width_ratios=[1.6, 1.0])
        for row, (run, res) in enumerate(zip(runs, results)):
            full, zoom = axes[2 * row], axes[2 * row + 1]
            t, _ = time_axis(res.steps, res.ts)
            _draw(full, signal, t, res, run, slice(None))
            t0, t1, zoom_title = zoom_window(run, res)
            ts = res.ts or 1.0
            _draw(zoom, signal, t, res, run, slice(int(round(t0 / ts)), int(round(t1 / ts)) + 1))
            full.set_title(run.title, fontsize=9, loc="left")
            zoom.set_title(f"enlarged (gray band): {zoom_title}", fontsize=9, loc="left")
            full.axvspan(t0, t1, color="0.88", zorder=0, label=None)
            peak = float(np.nanmax(np.abs(np.degrees(res.y if signal == "course" else res.u))))
            note = ""
            if signal == "course" and peak > 360:
                note = f"max |ψ| = {peak:,.0f}° ({peak / 360:.1f} turns)"
            elif signal == "rudder":
                note = f"max |δ| = {peak:,.0f}°" if peak >= 1000 else f"max |δ| = {peak:.3g}°"
            if note:
                full.set_title(note, fontsize=8, loc="right")
            if signal != "sliding":
                full.legend(loc="best", fontsize=8)
        fig.suptitle(title, fontsize=11)
        caption(fig, settings(), width=140, lead="Settings (ours where the paper gives none): ")
        figures[signal] = Plot(fig, axes)
    return figures


def plot_example1(runs: Sequence[Example1Run], results: Sequence[SimulationResult], out_dir: Path) -> list[Path]:
    """Writes the paper's three figures into ``out_dir`` and returns their paths."""
    paths = []
    for signal, plot in example1_figures(runs, results).items():
        path = out_dir / FIGURES[signal][0]
        plot.figure.savefig(path, dpi=110)
        paths.append(path)
    return paths
