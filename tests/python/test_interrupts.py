"""Ctrl-C during a long call: every entry point raises ``KeyboardInterrupt`` soon after
SIGINT (the README says within about 50 ms; the bound here allows for a loaded 2-core CI
machine), in a child process so that a call that ignores it fails the test instead of
hanging pytest. Each call would run for seconds to hours uninterrupted."""

import pytest
from child import run_child

# Sends SIGINT `DELAY` s into `call()` from another thread (as a terminal's Ctrl-C would
# arrive) and prints how long after `DELAY` the call raised KeyboardInterrupt (not after
# the thread sent it: a call holding the GIL would delay the thread, and the signal).
PRELUDE = """
import os, signal, threading, time
import numpy as np
import smpc_rs as sr

DELAY = 0.3

def fire():
    time.sleep(DELAY)
    os.kill(os.getpid(), signal.SIGINT)

ship = sr.models.ShipCourse(ts=0.1)
paper = sr.SMPC(lam=[-0.5])
horizon = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, horizon=25, u_min=-0.6, u_max=0.6, du_max=0.04)
horizon_128, horizon_256 = (
    sr.SMPC(lam=[-0.9], horizon=n, u_min=-0.6, u_max=0.6, du_max=0.04) for n in (128, 256)
)
python_plant = sr.models.PythonPlant(2, 0, f=lambda x, eta, p: x[1], g=lambda x, eta, p: 1.0)
# f costs about 50 us per step: a long run of the plant-enum instance of the loop
expression = sr.models.Expression(2, 0, f="x2+" + "+".join(["0*sin(x1)"] * 300), g="1")

def call():
    CALL

threading.Thread(target=fire, daemon=True).start()
start = time.perf_counter()
try:
    call()
    print("finished", time.perf_counter() - start)
except KeyboardInterrupt:
    print("interrupted", time.perf_counter() - (start + DELAY))
"""

CALLS = {
    # one run of the ship's 1-lane loop under the horizon law (about 25 us per step)
    "simulate, horizon law": "sr.simulate(ship, horizon, 1_000_000, reference=0.2)",
    "simulate, Expression plant": "sr.simulate(expression, paper, 1_000_000, reference=0.1)",
    "simulate, PythonPlant": "sr.simulate(python_plant, paper, 1_000_000, reference=0.1)",
    # the longest run allowed: one batch of 2**31 steps (was: steps=2**62, forever)
    "monte_carlo, one long batch": "sr.monte_carlo(ship, paper, sr._core.MAX_STEPS, 1)",
    # 6250 batches of 20,000 steps
    "monte_carlo, many batches": "sr.monte_carlo(ship, paper, 20_000, 200_000)",
    "monte_carlo, horizon law": "sr.monte_carlo(ship, horizon, 1_000_000, 32, reference=0.2)",
    "monte_carlo, PythonPlant": "sr.monte_carlo(python_plant, paper, 1_000_000, 4, reference=0.1)",
    "sweep": 'sr.sweep(ship, paper, {"gamma": [0.0, 0.5]}, 2, sr._core.MAX_STEPS)',
    # one step of 64,000 lanes of the horizon law (cold plans: about 2 s on an AMD EPYC;
    # 8000 lanes took 0.29 s once the planner's AVX2 build had FMA, under the 0.3 s delay)
    "BatchLaw.step": "horizon.bind(ship, batch=64_000).step(np.zeros((64_000, 2)), reference=0.2)",
    # laws whose single step takes milliseconds to seconds (issue #25: asked every 1,024
    # lane-steps whatever they cost, these answered after 2.98 s, 1.5 s, 3.4 s and 46 s;
    # with the GIL held, a BatchLaw step delayed the signal itself to its end): the
    # planner asks inside a step, about every 20 us of its work
    "simulate, horizon N = 256": "sr.simulate(ship, horizon_256, 1_000_000, reference=0.2)",
    "monte_carlo, horizon N = 256": "sr.monte_carlo(ship, horizon_256, 1_000_000, 256, reference=0.2)",
    "BatchLaw.step, horizon N = 128, 1032 lanes": (
        "horizon_128.bind(ship, batch=1032).step(np.zeros((1032, 2)), reference=0.2)"
    ),
    # fewer lanes than a chunk (never asked before), each a cold plan of about 90 ms
    "BatchLaw.step, horizon N = 256, 100 lanes": (
        "horizon_256.bind(ship, batch=100).step(np.zeros((100, 2)), reference=0.2)"
    ),
    # the roots of z^1024 + 0.5 (the QR iteration stalls, the fallback runs: seconds)
    "surface_roots": "sr.SMPC(lam=[0.5] + [0.0] * 1023).surface_roots()",
}


@pytest.mark.parametrize("name", list(CALLS))
def test_ctrl_c_stops_every_entry_point_within_a_second(name):
    out = run_child(PRELUDE.replace("CALL", CALLS[name]), timeout=60)
    status, seconds = out.split()
    assert status == "interrupted", out
    print(f"{name}: KeyboardInterrupt {1000 * float(seconds):.0f} ms after SIGINT")
    # The horizon law asks about every 20 us of its work (the paper's law's 1,024
    # lane-steps), Python's signals are looked at every 50 ms (`CHECK_INTERVAL`), and the
    # most work between two asks is one active-set iteration or one lane's condensing,
    # O(N^2), a small part of a cold N = 256 plan (50-90 ms). Measured: 40-110 ms after
    # SIGINT with a debug build on a 2-core AMD EPYC; 0.5 s allows for a loaded CI machine.
    assert float(seconds) < (0.5 if "horizon N" in name else 1.0)
