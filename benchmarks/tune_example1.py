"""Issue 24's second example: the paper's Example 1 (the ship at ts = 0.1 s on the
sinusoidal course of `smpc_rs.apps.example`, +-35 deg rudder, d = 0.05 + 0.01 n(k), +-10 % K
and T), the Pareto front of the p95 RMS tracking error against the p95 total variation of
the rudder (`tv_u`, chattering), NSGA-II over `poles`, `gamma`, `sigma` and `weight`, with
the paper's setting (Lambda -0.5, gamma = sigma = 0.5) and the README's course-keeping law
(Lambda -0.99, gamma 0, sigma 0.5) marked.

    python benchmarks/tune_example1.py [--trials 200] [--runs 100] [--out example1_pareto.png]
"""

from __future__ import annotations

import argparse
import time

import smpc_rs as sr
from smpc_rs.apps.example import DISTURBANCE, REF_AMPLITUDE, REF_PERIOD, RUDDER_LIMIT, TS, X0, reference_course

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
    readme = sr.SMPC(lam=[-0.99], gamma=0.0, sigma=0.5, **box)
    study = dict(
        reference=reference_course(STEPS, TS),
        x0=list(X0),
        disturbance=sr.disturbance.Gaussian(DISTURBANCE, 0.01),
        uncertainty={"K": 0.1, "T": 0.1},
    )
    t0 = time.perf_counter()
    res = sr.tune(
        ship,
        paper,
        {"poles": (0.3, 0.995), "gamma": (-0.9, 0.9), "sigma": (0.0, 0.9), "weight": ("log", 1e-8, 1e-1)},
        ["p95:rms_error", "p95:tv_u"],
        args.runs,
        STEPS,
        trials=args.trials,
        constraints={"diverged_fraction": 0.0},
        **study,
    )
    print(f"{args.trials} trials in {time.perf_counter() - t0:.0f} s; course {REF_AMPLITUDE} rad, {REF_PERIOD:g} s")
    for row in res.pareto:
        print({k: (round(v, 6) if isinstance(v, float) else v) for k, v in row.items()})
    picture = res.plot(references={"paper (gamma = sigma = 0.5)": paper, "README course keeping": readme})
    picture.figure.savefig(args.out, dpi=110)
    print(f"wrote {args.out}; {len(res.pareto)} Pareto points")


if __name__ == "__main__":
    main()
