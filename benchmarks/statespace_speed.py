"""Issue #21's speed target: the ship as the user writes it (the ODE (25) as a
``StateSpace`` with ``method="euler"``) against the built-in ``ShipCourse`` (26) and an
``Expression`` copy of (26), per closed-loop step, in one sitting:

* W1's study (``compare.py``: 2000 steps, uncertain T, K, alpha, noisy d) on one thread;
* one 2000-step ``simulate`` (median of many calls).

    python benchmarks/statespace_speed.py [--runs 4000] [--reps 5] [--calls 400]

Prints ns per step, the ratios to ``ShipCourse`` (target: StateSpace at most 1.5x) and
the machine. Needs a release build (``pip install .``), never the quick profile.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import compare  # noqa: E402

import smpc_rs as sr  # noqa: E402

SHIP = dict(T=compare.T0, K=compare.K0, alpha=compare.ALPHA0)


def plants() -> dict[str, sr.models.Plant]:
    return {
        "ShipCourse (26)": sr.models.ShipCourse(ts=compare.TS, **SHIP),
        "Expression (26)": sr.models.Expression(
            2,
            0,
            f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
            g="ts^2*K/T",
            dgain="-ts^2*K/T",
            params={"ts": compare.TS, **SHIP},
        ),
        "StateSpace (25), euler": sr.models.StateSpace(
            ("psi", "r"),
            "psi",
            rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
            ts=compare.TS,
            params=SHIP,
            method="euler",
        ),
    }


def initial(plant: sr.models.Plant) -> list[float]:
    """W1's x0 = [-0.05, 0] (heading -0.05 at rest) in the plant's own coordinates."""
    return [compare.X0[0], 0.0]


def study_seconds(plant: sr.models.Plant, runs: int, reps: int) -> float:
    yd = compare.reference()
    dist = sr.disturbance.Gaussian(mean=compare.D_MEAN, std=compare.D_STD)
    uncertainty = {"T": compare.REL, "K": compare.REL, "alpha": compare.REL}

    def once() -> None:
        sr.monte_carlo(
            plant,
            compare.CTRL,
            steps=compare.STEPS,
            runs=runs,
            reference=yd,
            x0=initial(plant),
            disturbance=dist,
            uncertainty=uncertainty,
            threads=1,
        )

    once()
    return compare.timed(once, reps)[0]


def simulate_seconds(plant: sr.models.Plant, calls: int) -> float:
    yd = compare.reference()
    x0 = initial(plant)
    for _ in range(20):
        sr.simulate(plant, compare.CTRL, compare.STEPS, yd, x0, disturbance=compare.D_MEAN)
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        sr.simulate(plant, compare.CTRL, compare.STEPS, yd, x0, disturbance=compare.D_MEAN)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=4000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--calls", type=int, default=400)
    args = ap.parse_args()
    info = compare.machine()
    print(f"machine: {info['cpu']} ({info['flags']}), {info['cores']} cores, load {info['load']:.2f}")
    rows = []
    for name, plant in plants().items():
        study = study_seconds(plant, args.runs, args.reps) / (args.runs * compare.STEPS) * 1e9
        single = simulate_seconds(plant, args.calls) / compare.STEPS * 1e9
        rows.append((name, study, single))
    base = rows[0]
    print(f"{'plant':<24} {'W1 study, 1 thread':>22} {'simulate (2000 steps)':>24}")
    for name, study, single in rows:
        print(
            f"{name:<24} {study:>9.2f} ns/step ({study / base[1]:4.2f}x) "
            f"{single:>11.1f} ns/step ({single / base[2]:4.2f}x)"
        )


if __name__ == "__main__":
    main()
