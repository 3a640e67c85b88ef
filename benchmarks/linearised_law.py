"""What the iterated linearisation of a model not affine in the input costs (docs/theory.md
12.6), per closed-loop step, beside the same plant written affine in the input:

* a kinematic bicycle's heading ``psi' = v/L tan(u)`` (the law linearises it at its own
  input until the input repeats: a few law evaluations per step);
* its small-angle version ``psi' = v/L u`` (affine: the paper's one evaluation).

Both as ``StateSpace`` with ``method="euler"``, a 90 deg turn under a 30 deg steering
limit, in a 2000-step ``simulate`` and in a one-thread ``monte_carlo`` of uncertain speeds.

    python benchmarks/linearised_law.py [--runs 2000] [--reps 7]

Prints medians of ``--reps`` and the ratio to the affine plant. Needs a release build.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import smpc_rs as sr

STEPS = 2000


def plant(rhs: str) -> sr.models.StateSpace:
    return sr.models.StateSpace(("psi",), "psi", rhs=(rhs,), ts=0.1, params={"v": 5.0, "L": 2.5}, method="euler")


def median_seconds(call, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    limit = math.radians(30.0)
    ctrl = sr.SMPC(lam=[], gamma=-0.6, sigma=0.5, u_min=-limit, u_max=limit)
    reference = math.radians(90.0)
    plants = {"tan(u), linearised": plant("v/L*tan(u)"), "u, affine": plant("v/L*u")}
    rows = {}
    for name, p in plants.items():
        one = median_seconds(lambda p=p: sr.simulate(p, ctrl, STEPS, reference=reference), args.reps)

        def study(p=p):
            sr.monte_carlo(p, ctrl, steps=STEPS, runs=args.runs, reference=reference, uncertainty={"v": 0.2}, threads=1)

        many = median_seconds(study, max(3, args.reps // 2))
        rows[name] = (one / STEPS * 1e9, many / (STEPS * args.runs) * 1e9)
    base = rows["u, affine"]
    print(f"{'plant':<22} {'simulate ns/step':>18} {'ratio':>6} {'study ns/run-step':>18} {'ratio':>6}")
    for name, (one, many) in rows.items():
        print(f"{name:<22} {one:>18.1f} {one / base[0]:>6.2f} {many:>18.2f} {many / base[1]:>6.2f}")


if __name__ == "__main__":
    main()
