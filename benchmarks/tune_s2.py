"""Issue 24's tuning target on scenario S2: the rate-limited horizon law under +-20 % `K`
and `T`, tuned by `sr.tune` against the README's S2 law and a random search.

    python benchmarks/tune_s2.py [--trials 200] [--runs 200] [--random-factor 5] [--validate 1000] [--sampler-seed 0]
                                 [--objective p95:settling_time]

S2 (`smpc_rs.apps.constrained.S2`): the paper's ship at ts = 1 s from rest on course 0, ordered
to 0.2 rad, rudder offset d = 0.05, rudder +-35 deg moving at most 2.32 deg/s; 400 steps;
`K` and `T` uniform within +-20 % per run (the law keeps the nominal model). Objective:
the 95th percentile over the runs of the settling time (|e| < 0.01 rad from then on), no
diverged run allowed (`--objective` another statistic, e.g. `p95:iae`, for the sampler
comparison; the printed figures are then in its units). Tuned: the surface pole (lam = -pole), gamma, sigma, horizon and
rate_weight (log). Targets: within `--trials` trials and 10 minutes, p95 at most 0.8x the
README law's; the best point's p95 on `--validate` fresh runs within 5 % of the tuned one;
beside it the best of a random search of `--random-factor` times as many trials (the same
runs). Prints one line per result and a JSON summary at the end; heavy (about a second of
both cores per trial): run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import optuna

import smpc_rs as sr
from smpc_rs.apps.constrained import HORIZON_LAW, S2

STEPS = 400
STUDY = dict(
    reference=S2.course,
    x0=[0.0, 0.0],
    disturbance=S2.offset,
    uncertainty={"K": 0.2, "T": 0.2},
    settling_band_abs=0.01,
)
SPACE = {
    "poles": (0.8, 0.97),
    "gamma": (-0.9, 0.9),
    "sigma": (0.0, 0.9),
    "horizon": range(10, 46),
    "rate_weight": ("log", 1e-12, 1e-6),
}
SETTLING = "p95:settling_time"
CONSTRAINTS = {"diverged_fraction": 0.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--random-factor", type=int, default=5, help="random search trials = factor x trials (0: none)")
    parser.add_argument("--validate", type=int, default=1000, help="fresh runs for the validation")
    parser.add_argument("--parallel-trials", type=int, default=1)
    parser.add_argument("--sampler-seed", type=int, default=0, help="both samplers' seed (the runs keep seed 0)")
    parser.add_argument("--objective", default=SETTLING, help="the statistic tuned (default: %(default)s)")
    args = parser.parse_args()
    objective = args.objective
    ship = sr.models.ShipCourse(ts=S2.ts)
    law = sr.SMPC(**HORIZON_LAW, **S2.limits())
    threads = 1 if args.parallel_trials > 1 else None
    summary: dict = {"machine": platform.machine(), "cores": os.cpu_count(), "load": os.getloadavg()}

    readme = sr.monte_carlo(ship, law, STEPS, args.runs, seed=0, **STUDY)
    target = 0.8 * sr.tuning.Objective.parse("objective", objective)(readme)
    summary["readme_law_p95"] = target / 0.8
    print(f"README S2 law (Lambda -0.9, N 25): {objective} {target / 0.8:.4g}; target <= {target:.4g}", flush=True)

    def run(sampler, trials):
        t0 = time.perf_counter()
        res = sr.tune(
            ship,
            law,
            SPACE,
            objective,
            args.runs,
            STEPS,
            constraints=CONSTRAINTS,
            trials=trials,
            sampler=sampler,
            threads=threads,
            parallel_trials=args.parallel_trials,
            **STUDY,
        )
        return res, time.perf_counter() - t0

    res, seconds = run(optuna.samplers.TPESampler(seed=args.sampler_seed), args.trials)  # seed 0: tune's default
    best = res.best_trial
    summary.update(
        tuned_p95=best.values[0], tuned_seconds=seconds, best=res.best, trials=args.trials, best_trial=best.number
    )
    print(
        f"tuned (TPE, {args.trials} trials): {objective} {best.values[0]:.4g} (first reached at trial {best.number}) "
        f"in {seconds:.0f} s: {res.best}",
        flush=True,
    )
    v = res.validate(args.validate)
    summary.update(validation_p95=v.values[objective], validation_diverged=v.values["diverged_fraction"])
    print(
        f"validation ({args.validate} fresh runs): {objective} {v.values[objective]:.4g} "
        f"({(v.values[objective] / best.values[0] - 1) * 100:+.1f} %), diverged {v.values['diverged_fraction']:.3f}",
        flush=True,
    )
    if args.random_factor > 0:
        n = args.random_factor * args.trials
        rnd, seconds = run(optuna.samplers.RandomSampler(seed=args.sampler_seed), n)
        value = rnd.best_trial.values[0]
        # the random search's best within the tuner's budget (its first --trials trials)
        first = [
            t.values[0]
            for t in rnd.study.trials[: args.trials]
            if t.state.name == "COMPLETE" and t.user_attrs["feasible"]
        ]
        same_budget = min(first, default=math.inf)
        summary.update(
            random_p95=value,
            random_seconds=seconds,
            random_trials=n,
            random_best_trial=rnd.best_trial.number,
            random_p95_first_trials=same_budget,
        )
        print(
            f"random search ({n} trials): {objective} {value:.4g} (first reached at trial {rnd.best_trial.number}) "
            f"in {seconds:.0f} s; its best of the first {args.trials}: {same_budget:.4g}",
            flush=True,
        )
    print(json.dumps(summary, default=lambda x: x if not isinstance(x, float) or math.isfinite(x) else str(x)))


if __name__ == "__main__":
    main()
