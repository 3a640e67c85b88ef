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

from . import _core
from ._simulate import SimulationResult, simulate
from .baselines import BoundaryLayerSMC, ReachingLawSMC
from .example import DISTURBANCE, LAM, X0, reference_course
from .models import ShipCourse

__all__ = ["CompareSetup", "compare_setup", "run_compare", "window_metrics", "write_compare"]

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


def write_compare(out: Path) -> list[Path]:
    """Runs the comparison and writes ``compare.csv``, ``compare.md`` and one figure per disturbance."""
    from .plotting import require_matplotlib

    plt = require_matplotlib()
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
    t = np.arange(STEPS) * TS
    windows = {"transient": slice(0, TRANSIENT_STEPS), "steady state (last 20 s)": slice(STEPS - 200, STEPS)}
    for i, dname in enumerate(setup.disturbances):
        fig, axes = plt.subplots(2, 2, figsize=(11, 6.5))
        for col, (wname, w) in enumerate(windows.items()):
            for cname in setup.controllers:
                res = runs[(dname, cname)]
                axes[0, col].plot(t[w], res.u[w], lw=0.9, label=cname)
                axes[1, col].plot(t[w], res.s[w], lw=0.9, label=cname)
            axes[0, col].set_title(f"rudder u, {wname}", fontsize=9)
            axes[1, col].set_title(f"sliding variable s, {wname}", fontsize=9)
            if col == 0:
                axes[0, col].set_yscale("symlog", linthresh=1.0)
            for ax in axes[:, col]:
                ax.grid(True, alpha=0.3)
                ax.set_xlabel("t [s]")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"Ship (Example 1), {dname}: SMPC vs discrete SMC on the same surface", fontsize=10)
        fig.tight_layout()
        path = out / f"compare_{i + 1}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
