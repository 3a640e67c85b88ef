"""The cost of an Expression plant against the built-in one, per Monte Carlo step.

    python benchmarks/expression_vs_builtin.py

Same study (the ship, 2000 steps, 20,000 runs, +-5 % uncertainty in K, one thread),
once with `sr.models.ShipCourse` and once with its `Expression` copy; medians of 5.
"""

import platform
import statistics
import time

import smpc_rs as sr

SHIP = sr.models.ShipCourse()
EXPR = sr.models.Expression(
    2,
    0,
    f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
    g="ts^2*K/T",
    dgain="-ts^2*K/T",
    params=SHIP.params,
)
CTRL = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
STEPS, RUNS = 2000, 20_000


def seconds(plant) -> float:
    t = time.perf_counter()
    sr.monte_carlo(plant, CTRL, STEPS, RUNS, x0=[-0.05, 0.0], disturbance=0.05, uncertainty={"K": 0.05}, threads=1)
    return time.perf_counter() - t


def ns_per_step(repeats: int = 7) -> tuple[float, float]:
    """Median ns per step of the built-in ship and of its Expression copy, the two timed
    in turn (so that a busy period of this shared machine slows both, not one)."""
    times = {"builtin": [], "expr": []}
    for _ in range(repeats):
        times["builtin"].append(seconds(SHIP))
        times["expr"].append(seconds(EXPR))
    return tuple(statistics.median(times[k]) / (STEPS * RUNS) * 1e9 for k in ("builtin", "expr"))


if __name__ == "__main__":
    builtin, expr = ns_per_step()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, 1 thread")
    print(f"built-in ShipCourse: {builtin:.2f} ns/step")
    print(f"Expression copy:     {expr:.2f} ns/step")
    print(f"ratio: {expr / builtin:.2f}x (target: at most 3x)")
