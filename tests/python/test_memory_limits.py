"""Requests larger than the memory there is: a ``MemoryError`` naming them, never an abort
of the interpreter ("memory allocation of N bytes failed", SIGABRT). The children run
under an address-space limit (``RLIMIT_AS``, what ``ulimit -v`` sets) 1 GiB above what
they use after start-up, so that the outcome does not depend on the machine."""

import pytest
from child import run_child

# `attempt(name, call)` prints "name ok" or "name MemoryError <message>".
PRELUDE = """
import resource
import numpy as np
import smpc_rs as sr

def vm_size():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmSize:"))

ship = sr.models.ShipCourse(ts=0.1)
paper = sr.SMPC(lam=[-0.5])
per_run = sr._core.study_bytes_per_run(ship._core)
sr.monte_carlo(ship, paper, 10, 1000)  # the pool's threads and their arenas, once
HEADROOM = 1 << 30
limit = vm_size() + HEADROOM
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

def sine_file(steps):  # a sweep file of `steps` steps with a sine reference (steps + r samples)
    import tempfile

    lines = ['plant = "ShipCourse"', "[controller]", "lam = [-0.5]", "[study]", f"steps = {steps}", "runs = 1",
             "reference = { sine = { amplitude = 0.1, period = 50 } }", "[grid]", "gamma = [0.1]"]
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(chr(10).join(lines))
    return fh.name

def attempt(name, call):
    try:
        call()
        print(name, "ok")
    except MemoryError as exc:
        print(name, "MemoryError", exc)
"""

HORIZON = "sr.SMPC(lam=[-0.9], horizon=25, u_min=-0.6, u_max=0.6, du_max=0.04)"
CASES = {
    # the case: 20M runs need 5.4 GB
    "monte_carlo, 20M runs": (
        "sr.monte_carlo(ship, paper, 1, 20_000_000)",
        r"runs = 20000000 \(302 bytes each\) needs about 5\.6 GiB for the results, which could not be allocated",
    ),
    # 160 bytes per run of headroom: the old estimate (128) let this through to an abort
    "monte_carlo, 160 bytes per run": (
        "sr.monte_carlo(ship, paper, 1, HEADROOM // 160)",
        r"runs = 6710886 \(302 bytes each\) needs about 1\.9 GiB",
    ),
    "monte_carlo, half the headroom": ("sr.monte_carlo(ship, paper, 1, HEADROOM // 2 // per_run)", None),
    "monte_carlo, recorded runs": (
        "sr.monte_carlo(ship, paper, 10_000_000, 4, record=[0, 1, 2, 3])",
        r"runs = 4 \(302 bytes each\) and steps x len\(record\) = 40000000 \(80 bytes each\) need about 3\.0 GiB",
    ),
    "simulate, 50M steps": (
        "sr.simulate(ship, paper, 50_000_000)",
        r"steps = 50000000 \(80 bytes each\) needs about 3\.7 GiB for the results",
    ),
    "simulate, the longest run": (
        "sr.simulate(ship, paper, sr._core.MAX_STEPS, disturbance=np.zeros(10))",
        r"steps = 2147483648 \(88 bytes each\) needs about 176\.0 GiB",
    ),
    # refused before the grid is built or any point runs
    "sweep, 10^4 points x 10^5 runs": (
        'sr.sweep(ship, paper, {"gamma": np.linspace(-0.5, 0.5, 100), "sigma": np.linspace(0, 0.9, 100)}, 10**5, 10)',
        r"grid points x runs = 1000000000 \(169 bytes each\) and runs = 100000 \(302 bytes each\) need about 157\.4 GiB",
    ),
    # a sweep file's reference of steps + r samples, counted before it is built
    "sweep file, a sine reference of the longest run": (
        "__import__('smpc_rs.apps.config').apps.config.load_sweep(sine_file(sr._core.MAX_STEPS))",
        r"sine reference samples \(steps \+ r\) = 2147483650 \(8 bytes each\) needs about 16\.0 GiB",
    ),
    "BatchLaw of 10^9 lanes": ("paper.bind(ship, batch=10**9)", r"batch = 1000000000 \(the lanes' memories\) needs"),
    # the horizon law's plans, about 3 kB per lane allocated as the memories are made and
    # in the first two steps, are counted by bind: 10^6 lanes passed bind (0.3 GB counted)
    # and aborted the first step (issue #25); 40,000 lanes fit and step (the second step
    # allocates the second set of memories' buffers)
    "BatchLaw of the N = 25 horizon law, 10^6 lanes": (
        f"{HORIZON}.bind(ship, batch=10**6).step(np.zeros((10**6, 2)))",
        r"batch = 1000000 \(the lanes' memories\) needs 32\d{8} bytes \(3\.0 GiB\)",
    ),
    # a study's law buffers per thread (a batch's plans in flight and the QP's workspace)
    # are part of the up-front count: the message names them (none for the paper's law)
    "simulate, N = 256 horizon law": (
        f"sr.simulate(ship, {HORIZON.replace('25', '256')}, sr._core.MAX_STEPS)",
        r"steps = 2147483648 \(80 bytes each\) and threads \(the law's buffers\) = 1 \(1206976 bytes each\)",
    ),
    "monte_carlo, N = 256 horizon law": (
        f"sr.monte_carlo(ship, {HORIZON.replace('25', '256')}, 1, 20_000_000, threads=2)",
        r"runs = 20000000 \(302 bytes each\) and threads \(the law's buffers\) = 2 \(1503056 bytes each\)",
    ),
    "BatchLaw of the N = 25 horizon law, 40,000 lanes": (
        f"[law.step(np.zeros((40_000, 2))) for law in [{HORIZON}.bind(ship, batch=40_000)] for _ in range(2)]",
        None,
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_a_request_beyond_the_memory_limit_is_a_memory_error(name):
    call, message = CASES[name]
    out = run_child(PRELUDE + f"attempt({name!r}, lambda: {call})\n", timeout=120)
    assert out.startswith(name + " "), out
    outcome = out[len(name) + 1 :].strip()
    if message is None:
        assert outcome == "ok"
    else:
        assert outcome.startswith("MemoryError "), outcome
        assert __import__("re").search(message, outcome), outcome


# Peak resident memory of one `monte_carlo` call of `runs` runs, above that of a small one.
# VmHWM, the address space's own high-water mark: `ru_maxrss` would start at the parent's
# resident size (Linux keeps the forked copy's peak across exec), so a large pytest process
# would hide the child's growth.
PEAK = """
import smpc_rs as sr

def peak():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmHWM:"))

names = [f"a{i}" for i in range(16)]
plants = {
    "ShipCourse": sr.models.ShipCourse(ts=0.1),
    "Expression with 16 parameters": sr.models.Expression(
        2, 0, f="x2+" + "+".join(f"{a}*0" for a in names), g="1", params={a: 1.0 for a in names}
    ),
}
plant = plants[PLANT]
sr.monte_carlo(plant, sr.SMPC(lam=[-0.5]), 1, 1000)
before = peak()
sr.monte_carlo(plant, sr.SMPC(lam=[-0.5]), 1, RUNS)
print(peak() - before, sr._core.study_bytes_per_run(plant._core))
"""


@pytest.mark.parametrize("plant", ["ShipCourse", "Expression with 16 parameters"])
def test_the_per_run_memory_estimate_bounds_the_measured_peak(plant):
    # The growth of the peak resident memory from 500,000 to 2,000,000 runs, per run:
    # the estimate the up-front check reserves must cover it, and be close (the study's
    # parts are counted, not guessed). Each size is measured twice and the larger kept:
    # the allocations are deterministic, but a loaded machine may reclaim a child's
    # file pages (its libraries) at the peak.
    peaks = {}
    for runs in (500_000, 2_000_000):
        code = PEAK.replace("PLANT", repr(plant)).replace("RUNS", str(runs))
        measured = [tuple(map(int, run_child(code, timeout=300).split())) for _ in range(2)]
        peaks[runs] = max(grown for grown, _ in measured)
        estimate = measured[0][1]
    per_run = (peaks[2_000_000] - peaks[500_000]) / 1_500_000
    print(f"{plant}: {per_run:.2f} bytes per run measured, {estimate} estimated")
    assert 0.95 * estimate <= per_run <= estimate


# Growth of the resident memory per lane when a batched horizon law is bound and stepped
# three times (its memories' plans and rollout buffers are all allocated by then), beside
# what bind counts per lane (read from its MemoryError for an impossible batch).
BOUND = """
import re
import numpy as np
import smpc_rs as sr

def resident():
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmRSS:"))

ship = MODEL
ctrl = sr.SMPC(lam=[-0.9], horizon=HORIZON, u_min=-0.6, u_max=0.6, du_max=0.04)
try:
    ctrl.bind(ship, batch=8 * 10**12)
except MemoryError as exc:
    counted = int(re.search(r"needs ([0-9]+) bytes", str(exc)).group(1)) / (8 * 10**12)
ctrl.bind(ship, batch=8).step(np.zeros((8, 2)))  # the thread's workspace, once
lanes = 20_000
xi = np.zeros((lanes, 2))
before = resident()
law = ctrl.bind(ship, batch=lanes)
for _ in range(3):
    law.step(xi)  # at rest on the reference: each plan converges at once
print((resident() - before) / lanes, counted)
"""


BOUND_MODELS = {
    "ShipCourse": "sr.models.ShipCourse(ts=0.1)",
    # A model that advances itself: its rollout also holds the input column and the
    # model's scratch (docs/theory.md, Section 11.5).
    "StateSpace": (
        'sr.models.StateSpace(("psi", "r"), "psi", rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"), ts=0.1, '
        'params={"K": 0.063, "T": 114.64, "alpha": 30.0}, method="euler")'
    ),
}


@pytest.mark.parametrize(
    "horizon, model", [(25, "ShipCourse"), (64, "ShipCourse"), (64, "StateSpace")], ids=["25", "64", "64-StateSpace"]
)
def test_bind_counts_the_memory_a_batched_horizon_law_takes(horizon, model):
    # What bind counts before making the lanes covers what the lanes take (to 2 %: the
    # binding's own buffers of the inputs and the resident memory's page rounding), and
    # is close to it (was 3.8 times short: the plans were not counted). The allocator's
    # holes beside aligned blocks vary with the heap's state (N = 25: 2,976 to 3,128 bytes
    # a lane measured for the same lanes, here and on a CI machine): bind counts a
    # sixteenth of the memories for them, so the measure lands between 0.9 and 1.
    script = BOUND.replace("HORIZON", str(horizon)).replace("MODEL", BOUND_MODELS[model])
    grown, counted = map(float, run_child(script, timeout=300).split())
    print(f"N = {horizon}, {model}: {grown:.0f} bytes per lane measured, {counted:.0f} counted")
    assert 0.9 * counted <= grown <= 1.02 * counted
