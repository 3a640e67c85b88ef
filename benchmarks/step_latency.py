"""Latency of the step API (``controller.bind(model)``), beside a pure-Python
implementation of the same law, in one run.

Rows (median over repeated timed loops, ns per call or per lane-step):

* ``BoundLaw.step`` with ``xi`` a tuple of floats and a float reference (the common case
  in a user's loop), and with ``xi`` a numpy array and a preview array;
* the same SMPC law (6)-(9), (13)-(14) on the ship (26) written in plain Python (what a
  user would write without the package; OpenSMC-style), checked to give the same ``u``;
* ``BoundLaw.step`` with ``xi``, an empty ``eta`` and the preview as tuples;
* ``BatchLaw.step`` for 1 and 64 lanes per call (its fixed cost), and for 10,000 lanes
  per call, per lane, including the numpy conversion of the inputs and the output array.

Run: ``python benchmarks/step_latency.py`` (after ``pip install .``, the release build).
"""

from __future__ import annotations

import platform
import statistics
import subprocess
import time

import numpy as np

import smpc_rs as sr

LAM, GAMMA, SIGMA = -0.5, 0.5, 0.5
TS, T, K, ALPHA = 0.1, 114.64, 0.063, 30.0
U_MAX = 0.6109


class PythonSMPC:
    """The SMPC law for r = 2 on the ship, eqs. (6)-(9), (13)-(14), in plain Python."""

    def __init__(self) -> None:
        self.s_m = None

    def step(self, xi, yd):
        e0, e1 = xi[0] - yd, xi[1] - yd
        s = LAM * e0 + e1  # (6)
        x1, x2 = xi
        dx = x2 - x1
        f = (TS / T - 1) * x1 + (2 - TS / T) * x2 - ALPHA / (T * TS) * dx**3  # (26)
        g = TS * TS * K / T
        known = LAM * e1 - yd + f  # [0 Lambda^T] xi_tilde - y_d(k+r) + f
        s_bar = 0.0 if self.s_m is None else s - self.s_m  # (8)-(9)
        reaching = known + GAMMA * s  # (7) without g u
        h = reaching + SIGMA * s_bar
        u = min(max(-h / g, -U_MAX), U_MAX)  # (14), clipped
        self.s_m = reaching + g * u
        return u


def per_call(fn, n: int, rounds: int = 7) -> float:
    """Median over ``rounds`` of the time per call of ``fn`` (called ``n`` times), ns."""
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n * 1e9)
    return statistics.median(times)


def cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"


def main() -> None:
    ship = sr.models.ShipCourse(ts=TS, T=T, K=K, alpha=ALPHA)
    ctrl = sr.SMPC(lam=[LAM], gamma=GAMMA, sigma=SIGMA, u_min=-U_MAX, u_max=U_MAX)
    law, py = ctrl.bind(ship), PythonSMPC()
    xi, ref = (0.01, 0.0102), 0.02
    # Same law, same numbers (to rounding: the Rust law fuses multiply-adds).
    for k in range(50):
        state = (0.01 + 1e-4 * k, 0.0102 + 1.1e-4 * k)
        a, b = law.step(state, reference=ref), py.step(state, ref)
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (k, a, b)

    n = 200_000
    rows = []
    t_tuple = per_call(lambda: law.step(xi, reference=ref), n)
    rows.append(("BoundLaw.step, xi tuple, float reference", t_tuple, "ns/call"))
    xi_arr, preview = np.array(xi), np.full(3, ref)
    t_array = per_call(lambda: law.step(xi_arr, reference=preview), n)
    rows.append(("BoundLaw.step, xi and preview numpy arrays", t_array, "ns/call"))
    tuple_preview = (ref, ref, ref)
    t_tuple_preview = per_call(lambda: law.step(xi, (), reference=tuple_preview), n)
    rows.append(("BoundLaw.step, xi, () eta and preview tuples", t_tuple_preview, "ns/call"))
    t_py = per_call(lambda: py.step(xi, ref), n)
    rows.append(("pure-Python SMPC step (same law)", t_py, "ns/call"))

    # The fixed cost of a batch call: 1 and 64 lanes of numpy arrays, a float reference.
    for lanes in (1, 64):
        small = ctrl.bind(ship, batch=lanes)
        small_states = np.tile(np.array(xi), (lanes, 1))
        t_small = per_call(lambda s=small, x=small_states: s.step(x, reference=ref), n // 4)
        rows.append((f"BatchLaw.step, {lanes} lane(s) (incl. numpy in/out)", t_small, "ns/call"))

    lanes = 10_000
    batch = ctrl.bind(ship, batch=lanes)
    states = np.column_stack([np.linspace(-0.05, 0.05, lanes), np.linspace(-0.05, 0.05, lanes) * 1.01])
    t_batch = per_call(lambda: batch.step(states, reference=ref), 300) / lanes
    rows.append((f"BatchLaw.step, {lanes} lanes (incl. numpy in/out)", t_batch, "ns/lane-step"))

    print(f"step API latency on {cpu()} (medians of 7 timed loops)")
    for name, value, unit in rows:
        print(f"  {name:<50} {value:8.1f} {unit}")
    print(f"  pure Python / BoundLaw.step (tuple): {t_py / t_tuple:.1f}x")


if __name__ == "__main__":
    main()
