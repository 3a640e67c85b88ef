"""Issue 24's second example: the paper's Example 1 (the ship at ts = 0.1 s on the
sinusoidal course of `smpc_rs.apps.example`, +-35 deg rudder, d = 0.05 + 0.01 n(k), +-10 % K
and T), the Pareto front of the p95 RMS tracking error against the p95 total variation of
the rudder (`tv_u`, chattering), NSGA-II over `poles`, `gamma`, `sigma` and `weight`, with
the paper's setting (Lambda -0.5, gamma = sigma = 0.5) and the course-keeping law of
`smpc-rs constrained` (docs/guides/actuators.md: Lambda -0.99, gamma 0, sigma 0.5; here
without its rate limit) marked. The runs start on course at rest: from the
paper's x0 (an initial yaw rate of 0.5 rad/s) no setting in the +-35 deg box recovers the
course within two periods (the first 200 trials all held the rudder at a stop for the
whole run and ended a full turn off), so the front would be a single point. The weight's
range brackets g^2 = (ts^2 K / T)^2 = 3.0e-11, where it starts to trade error for input
(from 1e-8 up the law barely moves).

    python benchmarks/tune_example1.py [--trials 200] [--runs 100] [--out example1_pareto.png]

(benchmarks/RESULTS.md: 2000 trials of 500 runs, --out docs/figures/tune_example1_pareto.png)
"""

from __future__ import annotations

import argparse
import time

import smpc_rs as sr
from smpc_rs.apps.example import DISTURBANCE, REF_AMPLITUDE, REF_PERIOD, RUDDER_LIMIT, TS, reference_course

STEPS = 6000  # two periods of the course


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--out", default="example1_pareto.png")
    args = parser.parse_args()
    ship = sr.models.ShipCourse(ts=TS)
    box = dict(u_min=-RUDDER_LIMIT, u_max=RUDDER_LIMIT)
    paper = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, **box)
    keeping = sr.SMPC(lam=[-0.99], gamma=0.0, sigma=0.5, **box)
    study = dict(
        reference=reference_course(STEPS, TS),
        x0=[0.0, 0.0],  # on course at rest (module doc)
        disturbance=sr.disturbance.Gaussian(DISTURBANCE, 0.01),
        uncertainty={"K": 0.1, "T": 0.1},
    )
    t0 = time.perf_counter()
    res = sr.tune(
        ship,
        paper,
        {"poles": (0.3, 0.995), "gamma": (-0.9, 0.9), "sigma": (0.0, 0.9), "weight": ("log", 1e-14, 1e-8)},
        ["p95:rms_error", "p95:tv_u"],
        args.runs,
        STEPS,
        trials=args.trials,
        constraints={"diverged_fraction": 0.0},
        **study,
    )
    print(f"{args.trials} trials in {time.perf_counter() - t0:.0f} s; course {REF_AMPLITUDE} rad, {REF_PERIOD:g} s")
    for row in res.pareto:
        print({k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in row.items()})
    marked = {"paper (gamma = sigma = 0.5)": paper, "course keeping (Lambda = -0.99)": keeping}
    for name, law in marked.items():
        # the marked law on the tuning's runs, and the front's least chattering at its error or less
        mc = sr.monte_carlo(ship, law, STEPS, args.runs, **study)
        err, tv = (sr.tuning.Objective.parse("objective", o)(mc) for o in ("p95:rms_error", "p95:tv_u"))
        better = [row for row in res.pareto if row["p95:rms_error"] <= err]
        least = min((row["p95:tv_u"] for row in better), default=float("nan"))
        print(f"{name}: p95 RMS error {err:.3g} rad, p95 tv_u {tv:.4g} rad; front at <= that error: tv_u {least:.4g}")
    picture = res.plot(references=marked)
    picture.figure.savefig(args.out, dpi=110)
    print(f"wrote {args.out}; {len(res.pareto)} Pareto points")


if __name__ == "__main__":
    main()
