"""SMPC against the classical discrete SMC baselines on the paper's ship (Example 1):
same plant, same disturbances, same surface, same metrics, split into the reaching
transient and the steady state, so the paper's claim that SMPC removes chattering
(Remark 2) can be checked where it applies.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from .._simulate import SimulationResult, simulate
from ..baselines import BoundaryLayerSMC, ReachingLawSMC
from ..models import ShipCourse
from .example import DISTURBANCE, LAM, X0, reference_course

__all__ = [
    "CompareSetup",
    "compare_figures",
    "compare_setup",
    "overlapping",
    "run_compare",
    "window_metrics",
    "write_compare",
]

#: The ship and its sampling period (Example 1 as in `example.py`).
TS = 0.1
#: Length of each run and of the reaching transient window.
STEPS = 3000
TRANSIENT_STEPS = 100  # the first 10 s
#: Metrics shown in the table, in order.
TABLE_METRICS = ("rms_error", "max_abs_u", "tv_u", "du_sign_changes", "rms_du", "hf_share")


@dataclass(frozen=True)
class CompareSetup:
    controllers: dict[str, Any]
    disturbances: dict[str, np.ndarray]


def compare_setup() -> CompareSetup:
    """The controllers and disturbances compared, with every gain stated.

    All use the surface ``Lambda = [-0.5]`` of Example 1. SMPC as in the paper
    (``gamma = sigma = 0.5``) and with ``gamma = -0.5`` (same decay rate, no sign
    alternation). The reaching law uses ``q ts = 0.5`` (the same decay rate) and a
    switching gain twice the disturbance's largest effect on ``s`` per step; the
    boundary layer is ten switching steps wide.
    """
    ship = ShipCourse(ts=TS)
    k = np.arange(STEPS)
    varying = DISTURBANCE + 0.05 * np.sin(2 * np.pi * k * TS / 20.0)  # a 20 s wave
    w_max = abs(ship.disturbance_gain) * float(np.max(np.abs(varying)))
    eps = 2 * w_max / TS
    phi = 10 * eps * TS
    q = 0.5 / TS
    return CompareSetup(
        controllers={
            "SMPC gamma=0.5 sigma=0.5": _core.SMPC(lam=list(LAM), gamma=0.5, sigma=0.5),
            "SMPC gamma=-0.5 sigma=0.5": _core.SMPC(lam=list(LAM), gamma=-0.5, sigma=0.5),
            "ReachingLawSMC": ReachingLawSMC(lam=list(LAM), q=q, eps=eps, ts=TS),
            "BoundaryLayerSMC": BoundaryLayerSMC(lam=list(LAM), q=q, eps=eps, ts=TS, phi=phi),
        },
        disturbances={"constant d=0.05": np.full(STEPS, DISTURBANCE), "d=0.05+0.05 sin(2 pi t/20 s)": varying},
    )


def window_metrics(res: SimulationResult, start: int, stop: int) -> dict[str, float]:
    """``res.metrics`` of the steps ``[start, stop)`` alone (all metrics, ``max_abs_u`` included,
    see only that window; the high-pass filter starts from rest at ``start``)."""
    w = slice(start, stop)
    eta = res.eta[w]
    out = _core.trajectory_metrics(
        np.ascontiguousarray(res.y[w]),
        np.ascontiguousarray(res.y_ref[w]),
        np.ascontiguousarray(res.s[w]),
        np.ascontiguousarray(res.u[w]),
        np.ascontiguousarray(eta).ravel(),
        eta.shape[1],
        0,
        0.25,
        None,
        None,
        1.0 if res.ts is None else res.ts,
    )
    return {name: float(v[0]) for name, v in out.items()}


def run_compare(setup: CompareSetup) -> tuple[list[dict[str, Any]], dict[tuple[str, str], SimulationResult]]:
    """Every controller under every disturbance; metric rows per regime, and the runs."""
    ship = ShipCourse(ts=TS)
    yd = reference_course(STEPS, TS)
    rows, runs = [], {}
    for dname, d in setup.disturbances.items():
        for cname, ctrl in setup.controllers.items():
            res = simulate(ship, ctrl, STEPS, yd, X0, None, d)
            runs[(dname, cname)] = res
            for regime, (a, b) in {
                "transient (0-10 s)": (0, TRANSIENT_STEPS),
                "steady state (150-300 s)": (STEPS // 2, STEPS),
            }.items():
                m = window_metrics(res, a, b)
                rows.append(
                    {"disturbance": dname, "controller": cname, "regime": regime, **{k: m[k] for k in TABLE_METRICS}}
                )
    return rows, runs


def _markdown(rows: list[dict[str, Any]]) -> str:
    head = ["disturbance", "regime", "controller", *TABLE_METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def fmt(v: Any) -> str:
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    for row in sorted(rows, key=lambda r: (r["disturbance"], r["regime"] != "transient (0-10 s)")):
        lines.append("| " + " | ".join(fmt(row[h]) for h in head) + " |")
    return "\n".join(lines) + "\n"


#: How each controller is drawn, so that curves lying on one another stay visible (widest first).
_STYLE = {
    "SMPC gamma=0.5 sigma=0.5": dict(color="C0", lw=3.2, alpha=0.45, ls="-"),
    "SMPC gamma=-0.5 sigma=0.5": dict(color="C1", lw=1.6, ls="--"),
    "ReachingLawSMC": dict(color="C2", lw=0.8, ls="-"),
    "BoundaryLayerSMC": dict(color="C3", lw=1.4, ls=":"),
}
#: The windows drawn: the reaching transient and the last 20 s of the steady state.
WINDOWS = {"transient, first 10 s": slice(0, TRANSIENT_STEPS), "steady state, last 20 s": slice(STEPS - 200, STEPS)}


def display_name(controller: str) -> str:
    """A controller's name in the figures, in the paper's symbols."""
    return controller.replace("gamma=", "γ = ").replace(" sigma=", ", σ = ")


def overlapping(curves: dict[str, np.ndarray], atol: float, rtol: float = 0.01) -> list[list[str]]:
    """Groups of curves that lie on one another: at every sample ``|a - b| <= rtol max(|a|, |b|) + atol``
    (so the reader is told that a hidden curve is there)."""
    groups: list[list[str]] = []
    for name, values in curves.items():
        for group in groups:
            ref = curves[group[0]]
            if np.all(np.abs(ref - values) <= rtol * np.maximum(np.abs(ref), np.abs(values)) + atol):
                group.append(name)
                break
        else:
            groups.append([name])
    return [g for g in groups if len(g) > 1]


def compare_figures(setup: CompareSetup, runs: dict[tuple[str, str], SimulationResult]) -> list[Any]:
    """One figure per disturbance: rudder and sliding variable (rows) in the transient and the
    steady state (columns), in degrees, one legend for all panels, overlapping curves named."""
    from ..plotting import caption, draw_bounds, engineering_scale, new_figure, symlog_beyond
    from .example import REF_AMPLITUDE, REF_PERIOD, RUDDER_LIMIT

    stops = np.degrees(RUDDER_LIMIT)
    t = np.arange(STEPS) * TS
    figures = []
    for dname in setup.disturbances:
        fig, axes = new_figure(2, 2, (11.0, 7.4))
        for col, (wname, w) in enumerate(WINDOWS.items()):
            ax_u, ax_s = axes[col], axes[2 + col]
            for ax, signal, name in ((ax_u, "u", "rudder δ"), (ax_s, "s", "sliding variable s")):
                curves = {c: np.degrees(getattr(runs[(dname, c)], signal)[w]) for c in setup.controllers}
                scale, prefix = (1.0, "") if signal == "u" else engineering_scale(np.concatenate(list(curves.values())))
                for cname, values in curves.items():
                    ax.plot(t[w], values * scale, label=display_name(cname), **_STYLE.get(cname, {}))
                peak = max(float(np.nanmax(np.abs(v))) for v in curves.values())
                linear_span = 2 * peak
                ax.set_ylabel(f"{name} [{prefix}deg]")
                if signal == "u":
                    draw_bounds(ax, -stops, stops, f"rudder stops ±{stops:.0f}° (not enforced)", color="0.35")
                    if peak > 10 * stops:
                        symlog_beyond(ax, stops, peak)
                        linear_span = 2 * stops
                ax.set_title(f"{name}, {wname}", fontsize=9, loc="left")
                ax.set_xlabel("time t [s]")
                ax.grid(True, alpha=0.3)
                groups = overlapping(curves, atol=0.005 * linear_span)
                if groups:
                    note = "; ".join(" = ".join(display_name(c) for c in g) for g in groups)
                    ax.text(
                        0.01,
                        0.02,
                        f"on one another:\n{note}",
                        transform=ax.transAxes,
                        fontsize=7,
                        va="bottom",
                        bbox=dict(boxstyle="round", fc="white", ec="0.7", alpha=0.9),
                    )
        handles, labels = axes[0].get_legend_handles_labels()
        # The title heads the shared legend: a separate suptitle would overlap an outside legend.
        title = f"Ship (Example 1), {dname}: SMPC vs discrete SMC on the same surface Λ = {list(LAM)}"
        fig.legend(handles, labels, loc="outside upper center", ncol=3, fontsize=8, title=title, title_fontsize=10)
        caption(
            fig,
            [
                f"ts = {TS} s, unbounded rudder, ψ_d = {REF_AMPLITUDE} rad · sin(2π t / {REF_PERIOD:g} s)",
                f"x0 = {list(X0)} rad",
                "reaching law: q ts = 0.5, ε twice the disturbance's largest effect on s per step",
                "boundary layer: φ = 10 ε ts",
            ],
            width=150,
            lead="Settings: ",
        )
        figures.append(fig)
    return figures


def write_compare(out: Path) -> list[Path]:
    """Runs the comparison and writes ``compare.csv``, ``compare.md`` and one figure per disturbance."""
    from ..plotting import require_matplotlib

    require_matplotlib()
    out.mkdir(parents=True, exist_ok=True)
    setup = compare_setup()
    rows, runs = run_compare(setup)
    written = []
    csv = out / "compare.csv"
    cols = list(rows[0])
    csv.write_text(",".join(cols) + "\n" + "".join(",".join(str(r[c]) for c in cols) + "\n" for r in rows))
    md = out / "compare.md"
    md.write_text(_markdown(rows))
    written += [csv, md]
    for i, fig in enumerate(compare_figures(setup, runs)):
        path = out / f"compare_{i + 1}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    return written
