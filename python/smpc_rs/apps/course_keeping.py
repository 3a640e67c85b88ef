"""Scenario S3 (issue #22): course keeping with real sensors, ``smpc-rs course-keeping``.

The paper's ship at ``ts = 0.1`` s holds course 0 for 20 minutes against a wind on the
rudder ``d(k) = 0.05 + 0.02 sin(2 pi t / 300 s) + 0.01 n(k)``, its heading measured by a
gyrocompass with 0.05 deg white noise (the yaw rate is not measured), the rudder limited
to +-35 deg and 2.32 deg/s. Every row runs in the same loop on the same wind and noise
(one realisation, common to all rows): the law is stepped from this loop as a user's
autopilot would be (the step API), and the plant advances by its own (26) through the
core's ``drift_gain``. The rows: SMPC on the true state (the bound no sensor reaches),
SMPC on the raw heading by differences, SMPC on the EKF's estimate, the offset-free
horizon law with a rate weight on the EKF's estimate, and a PID autopilot whose
derivative comes from the same EKF. The PID's gains and the horizon law's surface and
rate weight are each chosen by a search on the same scenario, with the same rule
(:func:`pid_gain_search`, :func:`horizon_design_search`). ``robustness`` then runs the best rows over ``runs`` ships
with ``K`` and ``T`` each drawn within +-10 % and independent noise.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from .._controllers import SMPC
from ..estimation import EKF
from ..models import ShipCourse
from .machine import describe

__all__ = [
    "Scenario",
    "PID",
    "ROWS",
    "run_row",
    "pid_gain_search",
    "horizon_design",
    "horizon_design_search",
    "table",
    "robustness",
]


@dataclass(frozen=True)
class Scenario:
    """S3's numbers (SI units but the angles, given in degrees where their names say so)."""

    ts: float = 0.1
    minutes: float = 20.0
    #: Wind on the rudder (rad): mean, sine amplitude and period (s), white-noise std.
    wind_mean: float = 0.05
    wind_amplitude: float = 0.02
    wind_period: float = 300.0
    wind_noise: float = 0.01
    gyro_deg: float = 0.05
    rudder_deg: float = 35.0
    rate_deg_s: float = 2.32
    #: The first minutes are not scored (the loops settle from the prior).
    transient_minutes: float = 5.0
    seed: int = 0
    #: The true ship's parameters (the models keep the nominal ones).
    K: float = 0.063
    T: float = 114.64

    @property
    def steps(self) -> int:
        return int(round(self.minutes * 60.0 / self.ts))

    @property
    def transient(self) -> int:
        return int(round(self.transient_minutes * 60.0 / self.ts))

    @property
    def du_max(self) -> float:
        """The rudder's largest change per step (rad)."""
        return float(np.radians(self.rate_deg_s) * self.ts)

    @property
    def u_max(self) -> float:
        return float(np.radians(self.rudder_deg))

    @property
    def gyro(self) -> float:
        return float(np.radians(self.gyro_deg))

    def ship(self) -> ShipCourse:
        """The true ship."""
        return ShipCourse(ts=self.ts, K=self.K, T=self.T)

    def model(self) -> ShipCourse:
        """The ship every controller and filter is designed on (nominal)."""
        return ShipCourse(ts=self.ts)

    def signals(self) -> tuple[np.ndarray, np.ndarray]:
        """The wind ``d(k)`` and the gyro's noise ``v(k)``, from ``seed`` (common to all rows)."""
        rng = np.random.default_rng(self.seed)
        k = np.arange(self.steps)
        sine = self.wind_amplitude * np.sin(2.0 * np.pi * k * self.ts / self.wind_period)
        wind = self.wind_mean + sine + self.wind_noise * rng.standard_normal(self.steps)
        return wind, self.gyro * rng.standard_normal(self.steps)

    def ekf(self) -> EKF:
        """The filter of every estimating row: heading, next heading and the rudder offset
        ``d`` of the nominal model; ``Q`` from the wind (its white part on ``x_2``, a random
        walk as fast as the sine's slope on ``d``), ``R`` the gyro's variance."""
        model = self.model()
        g = self.ts**2 * model.params["K"] / model.params["T"]
        slope = self.wind_amplitude * 2.0 * np.pi * self.ts / self.wind_period
        q = np.diag([0.0, (g * self.wind_noise) ** 2, 10.0 * slope**2])
        return EKF(model, q, self.gyro**2, p0=np.diag([self.gyro**2, self.gyro**2, 0.05**2]))


class PID:
    """A PID autopilot: ``u = -(kp e + kd r^ + ki sum(e ts))`` on the heading error ``e`` of
    the EKF's heading and its yaw rate ``r^ = (psi^(k+1) - psi^(k)) / ts`` (the same filter
    as SMPC's), clipped to the rudder's box and rate. The integral stops while the rudder
    is held at a limit and the error would push it further (conditional integration: no
    wind-up)."""

    def __init__(self, kp: float, kd: float, ki: float, scenario: Scenario) -> None:
        self.kp, self.kd, self.ki, self.sc = kp, kd, ki, scenario
        self.filter = scenario.ekf()
        self.integral = 0.0
        self.u_prev: Optional[float] = None

    def step(self, y: float, reference: float = 0.0) -> float:
        """``u(k)`` from the measured heading ``y(k)``."""
        sc, f = self.sc, self.filter
        f.step(y, self.u_prev)
        psi, psi_next = f.state
        e, rate = psi - reference, (psi_next - psi) / sc.ts
        wanted = -(self.kp * e + self.kd * rate + self.ki * self.integral)
        prev = 0.0 if self.u_prev is None else self.u_prev
        u = float(np.clip(np.clip(wanted, prev - sc.du_max, prev + sc.du_max), -sc.u_max, sc.u_max))
        # Integrating e moves `wanted` by -ki e ts: not while that pushes it further past the limit.
        if not (wanted - u) * e < 0.0:
            self.integral += e * sc.ts
        self.u_prev = u
        return u


@dataclass(frozen=True)
class Row:
    """One autopilot of the table: ``make(scenario)`` gives a ``(y, x) -> u`` step."""

    name: str
    make: Callable[[Scenario], Callable[[float, Sequence[float]], float]]
    estimating: bool = True


def _smpc(scenario: Scenario, **kw: Any) -> Any:
    return SMPC(u_min=-scenario.u_max, u_max=scenario.u_max, du_max=scenario.du_max, **kw)


#: The sliding surface and reaching law of the SMPC rows: a 10 s error time constant, a
#: smooth reaching phase (gamma < 0: no sign flip per step) and no feedback correction (the
#: estimate's disturbance does its job, docs/theory.md section 16).
SMPC_DESIGN: dict[str, Any] = {"lam": [-float(np.exp(-0.1 / 10.0))], "gamma": -0.95, "sigma": 0.0}
#: The horizon row's search (:func:`horizon_design_search`): the surface's error time
#: constant (s) and the rate weight, each point a 20-step horizon law with the offset-free
#: law's integral on top (faster surfaces put the rudder at its rate limit in a third of
#: the steps, measured; see the Real sensors guide).
HORIZON_TIME_CONSTANTS = (7.0, 10.0, 14.0)
HORIZON_RATE_WEIGHTS = (1e-9, 1e-8, 1e-7)


def horizon_design(tau: float, rate_weight: float, ts: float = 0.1) -> dict[str, Any]:
    """The horizon row's law for a surface time constant ``tau`` (s) and ``rate_weight``."""
    return {
        **SMPC_DESIGN,
        "lam": [-float(np.exp(-ts / tau))],
        "horizon": 20,
        "rate_weight": rate_weight,
        "integral_gain": 0.05,
    }


#: The rows without a filter have no disturbance estimate but the law's own integral (14.1).
STATE_DESIGN: dict[str, Any] = {**SMPC_DESIGN, "integral_gain": 0.05}


def _true_state(sc: Scenario) -> Callable[[float, Sequence[float]], float]:
    law = _smpc(sc, **STATE_DESIGN).bind(sc.model())
    return lambda y, x: law.step(x, reference=0.0)


def _differences(sc: Scenario) -> Callable[[float, Sequence[float]], float]:
    law = _smpc(sc, **STATE_DESIGN).bind(sc.model())
    last: list[float] = []

    def step(y: float, x: Sequence[float]) -> float:
        prev = last[0] if last else y
        last[:] = [y]
        return law.step([y, 2.0 * y - prev], reference=0.0)  # psi(k+1) ~ 2 psi(k) - psi(k-1)

    return step


def _estimated(design: dict[str, Any]) -> Callable[[Scenario], Callable[[float, Sequence[float]], float]]:
    def make(sc: Scenario) -> Callable[[float, Sequence[float]], float]:
        law = _smpc(sc, **design).bind(sc.model(), estimator=sc.ekf())
        return lambda y, x: law.step(y, reference=0.0)

    return make


def _pid(gains: tuple[float, float, float]) -> Callable[[Scenario], Callable[[float, Sequence[float]], float]]:
    def make(sc: Scenario) -> Callable[[float, Sequence[float]], float]:
        pid = PID(*gains, sc)
        return lambda y, x: pid.step(y)

    return make


ROWS: list[Row] = [
    Row("SMPC, true state (bound)", _true_state, estimating=False),
    Row("SMPC, heading by differences", _differences, estimating=False),
    Row("SMPC + EKF", _estimated(SMPC_DESIGN)),
]
HORIZON_ROW = "SMPC + EKF, offset-free horizon law"
PID_ROW = "PID + EKF (grid-searched gains)"


@dataclass
class RowResult:
    """A row's run: the true heading, the rudder and the time of each controller call."""

    name: str
    y: np.ndarray
    u: np.ndarray
    seconds: np.ndarray
    scenario: Scenario = field(repr=False)

    def metrics(self) -> dict[str, float]:
        """RMS and max course error (rad), RMS rudder rate (deg/s), ``du`` sign changes per
        minute, the share of steps at the rate limit, and the median time per step (us),
        over the scored part of the run."""
        sc, k0 = self.scenario, self.scenario.transient
        e, u = self.y[k0:], self.u[k0:]
        du = np.diff(u)
        flips = np.count_nonzero(np.sign(du[1:]) * np.sign(du[:-1]) < 0)
        return {
            "rms_error": float(np.sqrt(np.mean(e**2))),
            "max_abs_error": float(np.max(np.abs(e))),
            "rms_rate_deg_s": float(np.degrees(np.sqrt(np.mean(du**2))) / sc.ts),
            "flips_per_min": float(flips / (len(du) * sc.ts / 60.0)),
            "at_rate_limit": float(np.mean(np.abs(du) >= sc.du_max * (1.0 - 1e-9))),
            "us_per_step": float(np.median(self.seconds) * 1e6),
        }


def run_row(row: Row, scenario: Scenario) -> RowResult:
    """``row`` on ``scenario``'s ship, wind and noise, heading 0 from rest."""
    ship, (wind, noise) = scenario.ship(), scenario.signals()
    step = row.make(scenario)
    n = scenario.steps
    y, u, seconds = np.empty(n), np.empty(n), np.empty(n)
    x, dgain = [0.0, 0.0], ship.disturbance_gain
    clock = time.perf_counter
    for k in range(n):
        y[k] = x[0]
        start = clock()
        u[k] = step(x[0] + noise[k], x)
        seconds[k] = clock() - start
        f, g = ship.drift_gain(x)
        x = [x[1], f + g * u[k] + dgain * wind[k]]  # (26)
    return RowResult(row.name, y, u, seconds, scenario)


#: The PID search's grid: natural frequencies 0.01-0.16 rad/s and damping 0.4-1.6 of the
#: Nomoto loop (kp = w^2 T / K, kd = (2 zeta w T - 1) / K), integral times 30-1000 s and none.
PID_FREQUENCIES = (0.01, 0.02, 0.04, 0.06, 0.08, 0.12, 0.16)
PID_DAMPINGS = (0.4, 0.6, 0.8, 1.0, 1.2, 1.6)
PID_INTEGRAL_TIMES = (None, 1000.0, 300.0, 100.0, 30.0)


def pid_grid(scenario: Scenario) -> Iterable[tuple[float, float, float]]:
    """The grid's gain triples ``(kp, kd, ki)`` (every frequency, damping and integral time),
    from the nominal model."""
    K, T = scenario.model().params["K"], scenario.model().params["T"]
    for w, zeta, ti in itertools.product(PID_FREQUENCIES, PID_DAMPINGS, PID_INTEGRAL_TIMES):
        kp = w**2 * T / K
        yield kp, (2.0 * zeta * w * T - 1.0) / K, 0.0 if ti is None else kp / ti


def _best(points: list[dict], max_at_limit: float) -> dict:
    """The point with the least RMS course error among those at the rate limit in at most
    ``max_at_limit`` of the steps (all points if none is)."""
    allowed = [p for p in points if p["at_rate_limit"] <= max_at_limit] or points
    return min(allowed, key=lambda p: p["rms_error"])


def pid_gain_search(scenario: Scenario, max_at_limit: float = 0.05) -> tuple[tuple[float, float, float], list[dict]]:
    """The grid's gains with the least RMS course error among those at the rate limit in
    at most ``max_at_limit`` of the steps (the SMPC rows' own target), and every point's
    metrics."""
    points = []
    for gains in pid_grid(scenario):
        m = run_row(Row("PID", _pid(gains)), scenario).metrics()
        points.append({"kp": gains[0], "kd": gains[1], "ki": gains[2], **m})
    best = _best(points, max_at_limit)
    return (best["kp"], best["kd"], best["ki"]), points


def horizon_design_search(scenario: Scenario, max_at_limit: float = 0.05) -> tuple[dict[str, Any], list[dict]]:
    """The horizon row's design by the PID's rule (:func:`pid_gain_search`) over
    :data:`HORIZON_TIME_CONSTANTS` x :data:`HORIZON_RATE_WEIGHTS`, and every point's metrics."""
    points = []
    for tau, rate_weight in itertools.product(HORIZON_TIME_CONSTANTS, HORIZON_RATE_WEIGHTS):
        design = horizon_design(tau, rate_weight, scenario.ts)
        m = run_row(Row(HORIZON_ROW, _estimated(design)), scenario).metrics()
        points.append({"tau": tau, "rate_weight": rate_weight, **m})
    best = _best(points, max_at_limit)
    return horizon_design(best["tau"], best["rate_weight"], scenario.ts), points


def searched_rows(pid_gains: tuple[float, float, float], horizon: dict[str, Any]) -> list[Row]:
    """The two searched rows: the horizon law with ``horizon`` and the PID with ``pid_gains``."""
    return [Row(HORIZON_ROW, _estimated(horizon)), Row(PID_ROW, _pid(pid_gains))]


def table(scenario: Scenario, pid_gains: tuple[float, float, float], horizon: dict[str, Any]) -> list[RowResult]:
    """Every row of S3 on ``scenario``, the PID with ``pid_gains``, the horizon law ``horizon``."""
    return [run_row(row, scenario) for row in [*ROWS, *searched_rows(pid_gains, horizon)]]


def robustness(
    scenario: Scenario, rows: Sequence[Row], runs: int, spread: float = 0.1
) -> dict[str, dict[str, np.ndarray]]:
    """Each of ``rows`` over ``runs`` ships with ``K`` and ``T`` drawn in ``+-spread`` and
    their own wind and noise (run ``i``'s seed is ``scenario.seed + 1 + i``): per row, the
    metrics of every run as arrays."""
    rng = np.random.default_rng(scenario.seed)
    draws = rng.uniform(1.0 - spread, 1.0 + spread, size=(runs, 2))
    out: dict[str, dict[str, np.ndarray]] = {}
    for row in rows:
        per_run = []
        for i, (fk, ft) in enumerate(draws):
            sc = replace(scenario, K=scenario.K * fk, T=scenario.T * ft, seed=scenario.seed + 1 + i)
            per_run.append(run_row(row, sc).metrics())
        out[row.name] = {key: np.array([m[key] for m in per_run]) for key in per_run[0]}
    return out


#: The table's columns: the metric, its heading, its format.
COLUMNS = [
    ("rms_error", "RMS course error [rad]", "{:.2e}"),
    ("max_abs_error", "max abs course error [rad]", "{:.2e}"),
    ("rms_rate_deg_s", "RMS rudder rate [deg/s]", "{:.3f}"),
    ("flips_per_min", "du sign changes per min", "{:.0f}"),
    ("at_rate_limit", "share at the rate limit", "{:.3f}"),
    ("us_per_step", "time per step [us]", "{:.1f}"),
]


def markdown(results: Sequence[RowResult]) -> str:
    """The S3 table, one row per autopilot."""
    head = "| autopilot | " + " | ".join(title for _, title, _ in COLUMNS) + " |"
    lines = [head, "|---" * (len(COLUMNS) + 1) + "|"]
    for res in results:
        m = res.metrics()
        lines.append(f"| {res.name} | " + " | ".join(fmt.format(m[key]) for key, _, fmt in COLUMNS) + " |")
    return "\n".join(lines)


def robust_markdown(stats: dict[str, dict[str, np.ndarray]]) -> str:
    """Median and 95th percentile of each row's RMS course error and RMS rudder rate, and
    its worst share at the rate limit, over the robustness runs."""
    lines = [
        "| autopilot | runs | RMS course error, median / p95 [rad] | RMS rudder rate, median / p95 [deg/s] "
        "| share at the rate limit, worst |",
        "|---|---|---|---|---|",
    ]
    for name, m in stats.items():
        e, rate = m["rms_error"], m["rms_rate_deg_s"]
        lines.append(
            f"| {name} | {len(e)} | {np.median(e):.2e} / {np.percentile(e, 95):.2e} "
            f"| {np.median(rate):.3f} / {np.percentile(rate, 95):.3f} | {np.max(m['at_rate_limit']):.3f} |"
        )
    return "\n".join(lines)


def plot(results: Sequence[RowResult], path: Any) -> Any:
    """Course error and rudder of every row against time (minutes)."""
    from ..plotting import require_matplotlib

    require_matplotlib()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = results[0].scenario
    t = np.arange(sc.steps) * sc.ts / 60.0
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for res in results:
        if res.metrics()["rms_error"] > 0.01:  # a row off the scale is in the table, not the plot
            continue
        axes[0].plot(t, np.degrees(res.y), lw=0.8, label=res.name)
        axes[1].plot(t, np.degrees(res.u), lw=0.8, label=res.name)
    axes[0].set(ylabel="course error [deg]", title="S3: course keeping, heading measured with 0.05 deg noise")
    axes[1].set(xlabel="t [min]", ylabel="rudder [deg]", xlim=(0, sc.minutes))
    axes[1].set_title(f"rudder (limits +-{sc.rudder_deg:g} deg, {sc.rate_deg_s:g} deg/s)", fontsize=9)
    axes[0].axvspan(0, sc.transient_minutes, color="0.93", label="not scored")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_report(out: Any, runs: int = 1000, scenario: Scenario = Scenario()) -> list[Any]:
    """``smpc-rs course-keeping``: the PID search, the table, the figure and, over ``runs``
    uncertain ships, the best SMPC row against the PID (files in ``out``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    gains, grid = pid_gain_search(scenario)
    horizon, horizon_grid = horizon_design_search(scenario)
    results = table(scenario, gains, horizon)
    smpc = [r for r in results if r.name.startswith("SMPC +")]
    best = min(smpc, key=lambda r: r.metrics()["rms_error"])
    rows = {row.name: row for row in [*ROWS, *searched_rows(gains, horizon)]}
    stats = robustness(scenario, [rows[best.name], rows[PID_ROW]], runs) if runs else {}
    tau = -scenario.ts / float(np.log(-horizon["lam"][0]))
    md = out / "course_keeping.md"
    md.write_text(
        markdown(results)
        + f"\n\nPID gains (grid search, {len(grid)} points): kp = {gains[0]:.4g}, kd = {gains[1]:.4g}, "
        + f"ki = {gains[2]:.4g}. Horizon law (search, {len(horizon_grid)} points, the same rule): "
        + f"surface time constant {tau:.3g} s, rate_weight = {horizon['rate_weight']:.0e}.\n"
        + f"\nTimes per step measured on {describe()}.\n"
        + (f"\n{robust_markdown(stats)}\n" if stats else "")
    )
    data = {
        "table": {r.name: r.metrics() for r in results},
        "pid_gains": gains,
        "pid_grid": grid,
        "horizon_design": horizon,
        "horizon_grid": horizon_grid,
        "robustness": {name: {k: v.tolist() for k, v in m.items()} for name, m in stats.items()},
    }
    js = out / "course_keeping.json"
    js.write_text(json.dumps(data, indent=1))
    return [md, js, plot(results, out / "course_keeping.png")]
