"""Which way `sr.tune` uses the cores: one trial at a time, its study on every core
(`parallel_trials=1, threads=None`, the default), or several single-threaded trials at once
(`parallel_trials=cores, threads=1`).

    python benchmarks/tune_parallel.py [--trials 20] [--runs 200] [--steps 400] [--reps 3]

Both modes run the same points (a seeded random sampler proposes them in trial order
either way) of S2 under +-20 % K and T (`benchmarks/tune_s2.py`'s study): the one-step
rate-limited law (a cheap trial: the Python side's share shows) and the horizon law
(N in 10 .. 45: a heavy trial). Prints the median wall time of `--reps` tunes per mode.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import optuna
from tune_s2 import STUDY  # the same study (a sibling script: benchmarks/ is on the path)

import smpc_rs as sr
from smpc_rs.apps.constrained import HORIZON_LAW, S2

LAWS = {
    "one-step law": (
        sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, **S2.limits()),
        {"poles": (0.8, 0.97), "gamma": (-0.9, 0.9), "sigma": (0.0, 0.9)},
    ),
    "horizon law": (
        sr.SMPC(**HORIZON_LAW, **S2.limits()),
        {"poles": (0.8, 0.97), "gamma": (-0.9, 0.9), "horizon": range(10, 46)},
    ),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    ship = sr.models.ShipCourse(ts=S2.ts)
    modes = {
        f"one study on {cores} cores": dict(parallel_trials=1, threads=None),
        f"{cores} single-threaded trials at once": dict(parallel_trials=cores, threads=1),
    }
    for law_name, (law, space) in LAWS.items():
        values = {}
        for mode, kwargs in modes.items():
            times = []
            for _ in range(args.reps):
                t0 = time.perf_counter()
                res = sr.tune(
                    ship,
                    law,
                    space,
                    "p95:settling_time",
                    args.runs,
                    args.steps,
                    trials=args.trials,
                    sampler=optuna.samplers.RandomSampler(seed=0),
                    **kwargs,
                    **STUDY,
                )
                times.append(time.perf_counter() - t0)
            values[mode] = [t.values[0] for t in res.study.trials]
            print(
                f"{law_name}, {mode}: median {statistics.median(times):.2f} s "
                f"({', '.join(f'{t:.2f}' for t in times)}) for {args.trials} trials",
                flush=True,
            )
        same = len({tuple(v) for v in values.values()}) == 1
        print(f"{law_name}: both modes scored the same points the same: {same}; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
