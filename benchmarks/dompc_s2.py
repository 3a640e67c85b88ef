"""Scenario S2 with do-mpc's nonlinear MPC (benchmark only: ``pip install do-mpc``).

The paper's ship at ts = 1 s (the same discrete model (26) the smpc_rs plant runs), at
rest on course 0, a 0.2 rad course change, a rudder offset d = 0.05, rudder +-35 deg and
+-2.32 deg/s, 1200 s. do-mpc has no input-rate constraint, so the rudder is an augmented
state and its change per sample the input: ``delta(k+1) = delta(k) + ddelta(k)`` with
``|ddelta| <= 2.32 deg`` and ``|delta| <= 35 deg``; the applied rudder at step k is
``delta(k) + ddelta(k)`` (no extra delay, as for smpc_rs's rate-limited law). Horizon
60, cost on the tracking error ``(psi - psi_d)^2`` (stage and terminal) with a small
rate penalty. The model knows the offset ``d`` (a tracking-error MPC without it drifts
for ever: nothing in its cost or model integrates the error).

Writes ``dompc_s2.json`` beside this file (metrics, trajectories, time per step), which
``smpc-rs constrained --dompc benchmarks/dompc_s2.json`` adds to its table and plots.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

TS, T, K, ALPHA = 1.0, 114.64, 0.063, 30.0
G = TS**2 * K / T
D, REF, STEPS, HORIZON = 0.05, 0.2, 1200, 60
RUDDER, RATE = math.radians(35.0), math.radians(2.32) * TS


def drift(x1, x2):
    return (TS / T - 1) * x1 + (2 - TS / T) * x2 - ALPHA / (T * TS) * (x2 - x1) ** 3


def controller(rate_penalty: float):
    import do_mpc

    model = do_mpc.model.Model("discrete")
    x1 = model.set_variable("_x", "x1")
    x2 = model.set_variable("_x", "x2")
    delta = model.set_variable("_x", "delta")
    ddelta = model.set_variable("_u", "ddelta")
    rudder = delta + ddelta
    model.set_rhs("x1", x2)
    model.set_rhs("x2", drift(x1, x2) + G * (rudder - D))
    model.set_rhs("delta", rudder)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = HORIZON
    mpc.settings.t_step = TS
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes"}
    mpc.set_objective(lterm=(x1 - REF) ** 2, mterm=(x1 - REF) ** 2)
    mpc.set_rterm(ddelta=rate_penalty)
    mpc.bounds["lower", "_u", "ddelta"] = -RATE
    mpc.bounds["upper", "_u", "ddelta"] = RATE
    mpc.bounds["lower", "_x", "delta"] = -RUDDER
    mpc.bounds["upper", "_x", "delta"] = RUDDER
    mpc.setup()
    return mpc


def run(rate_penalty: float, steps: int = STEPS) -> dict:
    mpc = controller(rate_penalty)
    x = np.zeros(3)
    mpc.x0 = x.reshape(-1, 1)
    mpc.set_initial_guess()
    ys, us, times = [], [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        ddelta = float(mpc.make_step(x.reshape(-1, 1))[0, 0])
        times.append(time.perf_counter() - t0)
        u = x[2] + ddelta
        ys.append(x[0])
        us.append(u)
        x = np.array([x[1], drift(x[0], x[1]) + G * (u - D), u])
    return {"y": ys, "u": us, "seconds_per_step": float(np.median(times)), "rate_penalty": rate_penalty}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate-penalty", type=float, default=1e-3)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("dompc_s2.json"))
    args = ap.parse_args()
    result = run(args.rate_penalty)
    from smpc_rs.apps.constrained import s2_metrics

    result["metrics"] = s2_metrics(np.array(result["y"]), np.array(result["u"]), result["seconds_per_step"])
    args.out.write_text(json.dumps(result))
    print(json.dumps(result["metrics"], indent=1))


if __name__ == "__main__":
    main()
