"""How long ``StateSpace`` takes to derive its normal form when ``let`` names are built on
each other twice over (``a_i = 0.5 a_(i-1)^2 + a_(i-1)``: written out, ``a_depth`` has
``2^depth`` terms), and how long the derived model's single run takes (docs/theory.md 12.5).

    python benchmarks/let_chains.py [--depths 4 8 12 16 20 30] [--reps 3] [--stop-after 60]

Prints, per depth, the median seconds to build the plant (SymPy's import excluded), the
named values of the derived model and the length of the printed ``f``; and a 2000-step
``simulate``'s seconds. Depths after one that took longer than ``--stop-after`` seconds are
skipped (the derivation before the tape grew by about 2x per entry).
"""

from __future__ import annotations

import argparse
import statistics
import time

import sympy  # noqa: F401  (imported first: its import is not the derivation's time)

import smpc_rs as sr


def plant(depth: int) -> sr.models.StateSpace:
    lets = {"a0": "r"}
    for i in range(1, depth + 1):
        lets[f"a{i}"] = f"0.5*a{i - 1}^2 + a{i - 1}"
    return sr.models.StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", f"(K*u - r - 0.001*a{depth})/T"),
        ts=0.1,
        params={"T": 100.0, "K": 0.06},
        let=lets,
        method="euler",
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depths", type=int, nargs="+", default=[4, 8, 12, 16, 20, 30])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--stop-after", type=float, default=60.0)
    args = ap.parse_args()
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    print(f"{'depth':>5} {'build s':>9} {'named':>6} {'len(f)':>8} {'simulate 2000 s':>16}")
    for depth in args.depths:
        times = []
        for _ in range(args.reps):
            t0 = time.perf_counter()
            p = plant(depth)
            times.append(time.perf_counter() - t0)
            if times[-1] > args.stop_after:
                break
        nf = p.normal_form()
        t0 = time.perf_counter()
        sr.simulate(p, ctrl, 2000, reference=0.001, x0=[0.0, 0.0])
        run = time.perf_counter() - t0
        named = len(getattr(nf, "let", ()))
        print(f"{depth:>5} {statistics.median(times):>9.3f} {named:>6} {len(nf.f):>8} {run:>16.4f}", flush=True)
        if min(times) > args.stop_after:
            print(f"(deeper chains skipped: depth {depth} took more than {args.stop_after} s)")
            break


if __name__ == "__main__":
    main()
