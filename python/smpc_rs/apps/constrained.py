"""Scenario S2: a course change of the paper's ship with a real rudder (issue 14).

The paper's ship (eq. (26)) sampled at ``ts = 1 s``, at rest on course 0, ordered to a
new course 0.2 rad away, with a rudder offset ``d = 0.05`` (rad of rudder), a rudder of
+-35 deg that moves at most 2.32 deg/s (a steering gear going from 35 deg one side to 30
deg the other in 28 s), for 1200 s. Two laws of smpc_rs:

* the paper's one-step law (13), clipped to the stops and the rate: the best of a small
  grid of ``Lambda``, ``gamma``, ``sigma`` (:data:`ONE_STEP_GRID`), by settle time, then IAE;
* the horizon law (``horizon = 25``, :data:`HORIZON_LAW`), which plans around the limits;
  also under +-10 % uncertainty in ``K`` and ``T`` (:func:`uncertain_s2`).

``benchmarks/dompc_s2.py`` runs the same scenario with do-mpc's nonlinear MPC (horizon 60,
the rudder as an augmented state); ``smpc-rs constrained --dompc FILE`` adds its row.

Also: course keeping on the paper's ship at ``ts = 0.1 s`` under the README's Gaussian
disturbance (``d = 0.05 + 0.01 n(k)``), the bounded law with and without the rate limit.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .._core import SMPC
from .._simulate import SimulationResult, simulate
from ..disturbance import Gaussian
from ..exceptions import ParameterError
from ..models import ShipCourse

__all__ = [
    "HORIZON_LAW",
    "ONE_STEP_GRID",
    "S2",
    "course_keeping",
    "run_s2",
    "s2_metrics",
    "steady_error_deg",
    "write_constrained",
]

#: Settle band [rad]: settled from the first time after which ``|e| < 0.01`` for good.
SETTLE_BAND = 0.01


@dataclass(frozen=True)
class Scenario:
    """S2's fixed data."""

    ts: float = 1.0
    course: float = 0.2
    offset: float = 0.05
    rudder: float = math.radians(35.0)
    rate: float = math.radians(2.32)  # per second
    steps: int = 1200

    @property
    def du_max(self) -> float:
        """The rate limit per sample."""
        return self.rate * self.ts

    def limits(self) -> dict[str, Any]:
        return dict(u_min=-self.rudder, u_max=self.rudder, du_max=self.du_max)


S2 = Scenario()

#: The one-step law's grid (Lambda, gamma, sigma); the row reported is its best point.
ONE_STEP_GRID: dict[str, tuple[float, ...]] = {
    "lam": (-0.9, -0.95, -0.98),
    "gamma": (-0.9, -0.5, 0.0, 0.5),
    "sigma": (0.0, 0.5, 0.9),
}

#: The horizon law's tuning: on s = 0 the course error decays by 10 % per second; a plan of
#: 25 s sees the counter-rudder coming (20 s does not: 14 % overshoot; 30 s settles later,
#: 59 s, and costs a third more); no reaching term (gamma = 0: the plan already approaches
#: the surface as fast as the limits allow) and no correction (sigma = 0).
HORIZON_LAW: dict[str, Any] = dict(lam=[-0.9], gamma=0.0, sigma=0.0, horizon=25)


#: The share of the run, at its end, over which the steady error is averaged.
STEADY_SHARE = 0.1


def steady_error_deg(y: np.ndarray, sc: Scenario = S2) -> float:
    """The mean course error ``psi - psi_d`` [deg] over the last ``STEADY_SHARE`` of the run:
    the offset a run keeps after it settles (inside the settle band ``SETTLE_BAND`` a run may
    still sit off the ordered course for good, as the one-step law's correction does under a
    constant load)."""
    tail = y[-max(1, int(len(y) * STEADY_SHARE)) :]
    return math.degrees(float(np.mean(tail - sc.course)))


def s2_metrics(y: np.ndarray, u: np.ndarray, seconds_per_step: float, sc: Scenario = S2) -> dict[str, float]:
    """Settle time [s], steady error [deg] (``steady_error_deg``), overshoot [%], IAE [rad s],
    max |rudder| [deg], max rate [deg/s] and time per step [us] of a course change run."""
    e = y - sc.course
    outside = np.flatnonzero(~(np.abs(e) < SETTLE_BAND))
    settle = 0.0 if outside.size == 0 else float(outside[-1] + 1) * sc.ts
    du = np.diff(np.r_[0.0, u])
    return {
        "settle_s": settle,
        "steady_error_deg": steady_error_deg(y, sc),
        "overshoot_pct": max(0.0, float(np.max(y) - sc.course) / sc.course * 100.0),
        "iae": float(np.sum(np.abs(e)) * sc.ts),
        "max_rudder_deg": math.degrees(float(np.max(np.abs(u)))),
        "max_rate_deg_s": math.degrees(float(np.max(np.abs(du)))) / sc.ts,
        "us_per_step": seconds_per_step * 1e6,
    }


def run_s2(controller: SMPC, sc: Scenario = S2, repeat: int = 3) -> tuple[SimulationResult, dict[str, float]]:
    """S2 under ``controller``: the run and its metrics (time per step: best of ``repeat``)."""
    ship = ShipCourse(ts=sc.ts)
    best = math.inf
    res = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = simulate(ship, controller, sc.steps, reference=sc.course, x0=[0.0, 0.0], disturbance=sc.offset)
        best = min(best, time.perf_counter() - t0)
    assert res is not None
    return res, s2_metrics(res.y, res.u, best / sc.steps, sc)


def best_one_step(sc: Scenario = S2) -> tuple[dict[str, Any], SimulationResult, dict[str, float]]:
    """The grid point of :data:`ONE_STEP_GRID` that settles first (then: least IAE)."""
    best: Optional[tuple[tuple[float, float], dict[str, Any], SimulationResult, dict[str, float]]] = None
    for lam, gamma, sigma in itertools.product(*ONE_STEP_GRID.values()):
        params: dict[str, Any] = dict(lam=[lam], gamma=gamma, sigma=sigma)
        res, m = run_s2(SMPC(**params, **sc.limits()), sc, repeat=1)
        key = (m["settle_s"], m["iae"])
        if best is None or key < best[0]:
            best = (key, params, res, m)
    assert best is not None
    params = best[1]
    res, m = run_s2(SMPC(**params, **sc.limits()), sc)
    return params, res, m


def uncertain_s2(runs: int = 1000, rel: float = 0.1, sc: Scenario = S2) -> dict[str, float]:
    """The horizon law on S2 with ``K`` and ``T`` drawn uniformly within ``+-rel`` per run
    (the law keeps the nominal model): runs lost (diverged), and the worst settle time,
    overshoot and IAE over the runs."""
    from .._montecarlo import monte_carlo

    mc = monte_carlo(
        ShipCourse(ts=sc.ts),
        SMPC(**HORIZON_LAW, **sc.limits()),
        sc.steps,
        runs,
        reference=sc.course,
        x0=[0.0, 0.0],
        disturbance=sc.offset,
        uncertainty={"K": rel, "T": rel},
        record=list(range(runs)),
    )
    per_run = [s2_metrics(mc.trajectories[i].y, mc.trajectories[i].u, 0.0, sc) for i in range(runs)]
    return {
        "runs": float(runs),
        "lost": float(np.sum(mc.metrics["diverged"])),
        "worst_settle_s": max(m["settle_s"] for m in per_run),
        "worst_overshoot_pct": max(m["overshoot_pct"] for m in per_run),
        "worst_iae": max(m["iae"] for m in per_run),
    }


def course_keeping(steps: int = 10_000, runs: int = 20) -> list[dict[str, Any]]:
    """The paper's ship at ts = 0.1 s on course 0 under ``d = 0.05 + 0.01 n(k)``: the
    README's bounded law (Lambda = -0.5, gamma = sigma = 0.5, +-35 deg) without and with the
    rate limit (2.32 deg/s), and laws whose surface the gear can follow (Lambda = -0.99: the
    error decays by 10 % per second, as in S2): steady-state (second half) du sign changes
    per 1000 steps, largest rate, RMS course error; means over ``runs`` runs."""
    from .._montecarlo import monte_carlo

    ship = ShipCourse(ts=0.1)
    rudder, du_max = math.radians(35.0), math.radians(2.32) * 0.1
    box: dict[str, Any] = dict(u_min=-rudder, u_max=rudder)
    readme: dict[str, Any] = dict(lam=[-0.5], gamma=0.5, sigma=0.5, **box)
    slow: dict[str, Any] = dict(lam=[-0.99], gamma=0.0, sigma=0.5, **box)
    rows = []
    for name, params in (
        ("README's bounded law, no rate limit", readme),
        ("README's bounded law, rate limit 2.32 deg/s", {**readme, "du_max": du_max}),
        ("one-step law, Lambda = -0.99, rate limit 2.32 deg/s", {**slow, "du_max": du_max}),
        ("horizon law N = 10, Lambda = -0.99, rate limit 2.32 deg/s", {**slow, "du_max": du_max, "horizon": 10}),
    ):
        mc = monte_carlo(
            ship,
            SMPC(**params),
            steps,
            runs,
            reference=0.0,
            x0=[0.0, 0.0],
            disturbance=Gaussian(0.05, 0.01),
            record=[0],
        )
        window = np.diff(mc.trajectories[0].u[steps // 2 :])
        rows.append(
            {
                "law": name,
                "du_sign_changes_per_1000": float(np.mean(mc.metrics["du_sign_changes"])) / (steps / 2) * 1000,
                "max_rate_deg_s": math.degrees(float(np.max(np.abs(window)))) / 0.1,
                "rms_error_rad": float(np.mean(mc.metrics["rms_error"])),
            }
        )
    return rows


def _table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        cells = [f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c]) for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


COLUMNS = [
    "law",
    "settle_s",
    "steady_error_deg",
    "overshoot_pct",
    "iae",
    "max_rudder_deg",
    "max_rate_deg_s",
    "us_per_step",
]


def load_dompc(path: Path) -> tuple[str, np.ndarray, np.ndarray, dict[str, Any]]:
    """A ``benchmarks/dompc_s2.py`` result (JSON with ``y``, ``u`` and ``metrics``) as a row of
    the S2 table; a ``ParameterError`` naming ``dompc`` and the file if it cannot be read."""
    allowed = "a benchmarks/dompc_s2.py result: JSON with y, u and metrics"
    try:
        data = json.loads(path.read_text())
        row = (f"do-mpc NMPC, horizon 60 (benchmarks/{path.name})", np.array(data["y"]), np.array(data["u"]))
        # the steady error from the run itself (results written before it was a column lack it)
        given = {**data["metrics"], "steady_error_deg": steady_error_deg(row[1])}
        metrics = {c: float(given[c]) for c in COLUMNS[1:]}
    except OSError as exc:
        problem = f"cannot read the file: {exc.strerror or exc}"
        raise ParameterError(f"dompc {path}: {problem}", "dompc", allowed, str(path)) from exc
    except (ValueError, KeyError, TypeError) as exc:
        problem = f"missing {exc}" if isinstance(exc, KeyError) else str(exc).split("\n")[0]
        raise ParameterError(f"dompc {path}: not {allowed} ({problem})", "dompc", allowed, str(path)) from None
    return (*row, metrics)


def write_constrained(out: Path, dompc: Optional[Path] = None, uncertain_runs: int = 1000) -> list[Path]:
    """Runs S2 (with ``uncertain_runs`` runs under +-10 % ``K``, ``T``) and the
    course-keeping study, writes ``constrained.csv``, ``constrained.md``,
    ``constrained_course.png`` and ``constrained_rudder.png``; returns the paths.
    ``dompc``: a ``benchmarks/dompc_s2.py`` result to add as a row, read before any work."""
    from ..plotting import require_matplotlib

    require_matplotlib()
    dompc_run = None if dompc is None else load_dompc(Path(dompc))
    out.mkdir(parents=True, exist_ok=True)
    params, one_res, one = best_one_step()
    hz_res, hz = run_s2(SMPC(**HORIZON_LAW, **S2.limits()))
    runs = [
        (
            f"one-step law (13), clipped (best of grid: Lambda={params['lam'][0]}, gamma={params['gamma']}, "
            f"sigma={params['sigma']})",
            one_res.y,
            one_res.u,
            one,
        ),
        (f"horizon law N={HORIZON_LAW['horizon']} (Lambda={HORIZON_LAW['lam'][0]})", hz_res.y, hz_res.u, hz),
    ]
    if dompc_run is not None:
        runs.append(dompc_run)
    rows = [{"law": name, **m} for name, _, _, m in runs]
    robust = uncertain_s2(uncertain_runs)
    keeping = course_keeping()

    csv_path = out / "constrained.csv"
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows({c: r[c] for c in COLUMNS} for r in rows)
    md_path = out / "constrained.md"
    md_path.write_text(
        "S2: ship at ts = 1 s, 0.2 rad course change, d = 0.05, rudder +-35 deg and +-2.32 deg/s, 1200 s\n\n"
        + _table(rows, COLUMNS)
        + f"\n\nsettle_s: from then on |psi - psi_d| < {SETTLE_BAND} rad; steady_error_deg: the mean of "
        + f"psi - psi_d over the last {STEADY_SHARE:.0%} of the run, an offset kept for good inside the band "
        + "(the one-step law's correction leaves one under the constant load d)"
        + f"\n\nThe horizon law under +-10 % K and T ({int(robust['runs'])} runs, nominal model): "
        + f"{int(robust['lost'])} runs lost; worst settle {robust['worst_settle_s']:.0f} s, "
        + f"worst overshoot {robust['worst_overshoot_pct']:.2f} %, worst IAE {robust['worst_iae']:.3f}"
        + "\n\nCourse keeping, ts = 0.1 s, d = 0.05 + 0.01 n(k), 10,000 steps (means of 20 runs, second half)\n\n"
        + _table(keeping, ["law", "du_sign_changes_per_1000", "max_rate_deg_s", "rms_error_rad"])
        + "\n"
    )
    return [csv_path, md_path, *_plots(out, runs)]


def _plots(out: Path, runs: list) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(S2.steps) * S2.ts
    paths = []
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.axhline(math.degrees(S2.course), color="0.3", lw=0.8, ls="--", label="ordered course")
    band = f"settle band ±{math.degrees(SETTLE_BAND):.2f}° (|e| < {SETTLE_BAND:g} rad)"
    ax.axhspan(math.degrees(S2.course - SETTLE_BAND), math.degrees(S2.course + SETTLE_BAND), color="0.9", label=band)
    for name, y, _, _ in runs:
        ax.plot(t, np.degrees(y), label=name, lw=1.2)
    ax.set(xlabel="t [s]", ylabel="course psi [deg]", xlim=(0, 400), title="S2: 0.2 rad course change")
    ax.legend(fontsize=7, loc="lower right")
    path = out / "constrained_course.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    paths.append(path)

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, _, u, _ in runs:
        axes[0].plot(t, np.degrees(u), label=name, lw=1.2)
        axes[1].plot(t, np.degrees(np.diff(np.r_[0.0, u])) / S2.ts, lw=1.2)
    for sign in (-1, 1):
        axes[0].axhline(sign * math.degrees(S2.rudder), color="k", lw=0.8, ls=":")
        axes[1].axhline(sign * math.degrees(S2.rate), color="k", lw=0.8, ls=":")
    axes[0].set(ylabel="rudder delta [deg]", title="rudder and its rate; dotted: the limits")
    axes[1].set(xlabel="t [s]", ylabel="rudder rate [deg/s]", xlim=(0, 400))
    axes[0].legend(fontsize=7)
    path = out / "constrained_rudder.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    paths.append(path)
    return paths
