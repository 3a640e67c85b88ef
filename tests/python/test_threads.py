"""A law used from several threads: one thread at a time steps it, any thread reads it.

A step that lets the GIL go (a ``PythonPlant``'s callable, a batch long enough to run
detached) used to leave pyo3's borrow flag set, so that every other use of the law
raised ``RuntimeError: Already (mutably) borrowed``. Now a read never fails: during a
step of a ``PythonPlant`` law it sees the law as it was before that step, during a
detached batch step it waits for the step and sees the law after it; and a second
thread's ``step``, ``reset`` or ``set_state`` raises ``ConcurrentUseError`` and changes
nothing.
"""

import pickle
import threading
import time

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.estimation import EKF

CTRL = sr.SMPC(lam=[-0.5], gamma=0.4, sigma=0.3)
XI = [0.03, 0.01]
REFERENCE = 0.1
# A handshake waits at most this long (a failure, not a hang, if the other side never comes).
WAIT = 10.0


def ship_callables(on_call):
    """The ship course model as Python callables; ``on_call()`` runs in each call of ``g``."""
    p0 = sr.models.ShipCourse().params

    def g(x, eta, p):
        on_call()
        return p["ts"] ** 2 * p["K"] / p["T"]

    return sr.models.PythonPlant(
        2,
        0,
        f=lambda x, eta, p: (
            (p["ts"] / p["T"] - 1) * x[0]
            + (2 - p["ts"] / p["T"]) * x[1]
            - p["alpha"] / (p["T"] * p["ts"]) * (x[1] - x[0]) ** 3
        ),
        g=g,
        dgain=lambda p: -(p["ts"] ** 2) * p["K"] / p["T"],
        params=dict(p0),
    )


def reads(law):
    """What a monitor reads: k, state (refused for a law with an estimator), last, estimate."""
    state = None if law.estimator is not None else law.state
    return law.k, state, law.last, law.estimate


def same(a, b):
    """``a == b`` for reads holding dicts of arrays (a batch's ``last``, an ``estimate``)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[key], b[key]) for key in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return bool(a == b)


def ship_ekf():
    """An EKF of the ship (its equations as the built-in model: an EKF needs them exactly)."""
    return EKF(
        sr.models.ShipCourse(), np.diag([1e-10, 1e-8, 1e-8]), 1e-6, x0=[0.0, 0.0], p0=np.diag([1e-4, 1e-4, 1e-2])
    )


def xi_of(k, lanes=None):
    """The measurement fed at step ``k`` (varied, so that each step's state is its own)."""
    xi = [XI[0] + 0.001 * k, XI[1] - 0.0005 * k]
    return xi if lanes is None else np.tile(xi, (lanes, 1)) + 1e-4 * np.arange(lanes)[:, None]


# How each binding is made from a plant, and its measurement at step k.
BINDINGS = {
    "single": (lambda plant: CTRL.bind(plant), lambda k: xi_of(k)),
    "estimated": (lambda plant: CTRL.bind(plant, estimator=ship_ekf()), lambda k: 0.01 + 0.001 * k),
    "batch": (lambda plant: CTRL.bind(plant, batch=3), lambda k: xi_of(k, 3)),
}


@pytest.mark.parametrize("binding", BINDINGS)
def test_reads_during_a_step_see_the_law_between_steps(binding):
    # The callable hands over to the monitor in the middle of each step (waiting on an
    # Event lets the GIL go) and waits until it has read: every read is a mid-step read.
    read_now, read_done = threading.Event(), threading.Event()
    in_step = threading.local()

    def on_call():
        if getattr(in_step, "pending", False):
            in_step.pending = False
            read_now.set()
            assert read_done.wait(WAIT), "the monitor did not read"
            read_done.clear()

    bind, measured = BINDINGS[binding]
    law = bind(ship_callables(on_call))
    steps = 300
    seen, failures = [], []

    def monitor():
        for _ in range(steps):
            if not read_now.wait(WAIT):
                failures.append("no step asked for a read")
                return
            read_now.clear()
            try:
                seen.append(reads(law))
            except Exception as e:  # noqa: BLE001 -- any failure of a read is the defect
                failures.append(repr(e))
            read_done.set()

    between = [reads(law)]  # the law before step 0, then after each step
    t = threading.Thread(target=monitor)
    t.start()
    for k in range(steps):
        in_step.pending = True
        law.step(measured(k), reference=REFERENCE)
        between.append(reads(law))
    t.join(WAIT)
    assert failures == []
    assert len(seen) == steps
    # The read during step k is the law after step k - 1: k, state, last all of that moment.
    assert [s[0] for s in seen] == list(range(steps))
    for k, s in enumerate(seen):
        assert same(s, between[k])
    # Each step changed its last step (and estimate): the comparison above tells steps apart.
    assert not any(same(between[k][2:], between[k + 1][2:]) for k in range(steps))
    assert between[-1][0] == steps


def test_a_callable_reading_its_own_law_sees_it_and_cannot_step_it():
    # The law's own plant calls back into the law mid-step, on the stepping thread.
    law = None
    got, errors = [], []

    def on_call():
        if law is not None and len(got) < 3:
            got.append(law.k)
            for call in (lambda: law.step(XI), law.reset, lambda: law.set_state(law.state)):
                try:
                    call()
                except sr.ConcurrentUseError as e:
                    got.append(str(e))
                    errors.append(e)
                else:
                    got.append("no error")

    law = CTRL.bind(ship_callables(on_call))
    twin = CTRL.bind(ship_callables(lambda: None))
    u = law.step(XI, reference=REFERENCE)
    assert got[0] == 0
    for message in got[1:4]:
        assert "stepped by one thread at a time" in message
    assert [m.split(":")[0] for m in got[1:4]] == ["BoundLaw.step", "BoundLaw.reset", "BoundLaw.set_state"]
    # It pickles as the package's exceptions do (studies send them back from workers).
    for err in errors:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is sr.ConcurrentUseError and back.args == err.args
    # The refused calls changed nothing: the step is the one an untouched law takes.
    assert u == twin.step(XI, reference=REFERENCE)
    assert law.state == twin.state and law.k == 1


def stepped_by_threads(law, step, threads=4, calls=100):
    """``step(law)`` called at least ``calls`` times from each of ``threads`` threads at
    once, and on until one call was refused (at most ``WAIT`` seconds: whether two calls
    overlap is up to the scheduler); returns the successful steps' results and the
    ConcurrentUseErrors' messages, and records anything else raised."""
    results, refused, other = [], [], []
    start = threading.Barrier(threads)
    deadline = time.monotonic() + WAIT

    def worker():
        start.wait()
        made = 0
        while made < calls or (not refused and time.monotonic() < deadline):
            made += 1
            try:
                results.append(step(law))
            except sr.ConcurrentUseError as e:
                refused.append(str(e))
            except Exception as e:  # noqa: BLE001 -- anything else is the defect
                other.append(repr(e))

    pool = [threading.Thread(target=worker) for _ in range(threads)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    assert other == []
    assert len(results) + len(refused) >= threads * calls
    return results, refused


def test_four_threads_stepping_one_law_either_step_or_are_refused():
    # time.sleep(0) lets the GIL go inside each step: the other threads run meanwhile.
    law = CTRL.bind(ship_callables(lambda: time.sleep(0)))
    results, refused = stepped_by_threads(law, lambda law: law.step(XI, reference=REFERENCE))
    assert refused, "no call overlapped a step: the test did not exercise the contract"
    assert results
    assert all("BoundLaw.step: the law is being stepped by another thread" in m for m in refused)
    # Every successful step was a whole step, none disturbed by a refused one: a law
    # stepped the same number of times alone ends where this one did, through the same u.
    replay = CTRL.bind(ship_callables(lambda: None))
    alone = [replay.step(XI, reference=REFERENCE) for _ in results]
    assert law.k == len(results)
    assert law.state == replay.state
    assert sorted(results) == sorted(alone)


def test_threads_stepping_a_long_batch_step_either_step_or_are_refused():
    # 65,536 lanes are more work than a step keeps the GIL for: it runs detached, long
    # enough (about a millisecond) for the other thread to take the GIL meanwhile.
    lanes = 65536
    law = CTRL.bind(sr.models.ShipCourse(), batch=lanes)
    xi = xi_of(0, lanes)
    results, refused = stepped_by_threads(law, lambda law: law.step(xi, reference=REFERENCE), threads=2, calls=10)
    assert refused, "no call overlapped a step: the test did not exercise the contract"
    assert all("BatchLaw.step: the law is being stepped by another thread" in m for m in refused)
    replay = CTRL.bind(sr.models.ShipCourse(), batch=lanes)
    alone = [replay.step(xi, reference=REFERENCE) for _ in results]
    assert law.k == len(results)
    assert law.state == replay.state
    assert sorted(u.tobytes() for u in results) == sorted(u.tobytes() for u in alone)


def test_reads_during_long_batch_steps_never_fail():
    # The step runs detached: a read waits for it (no copy of 4,096 lanes' memories per
    # step) and sees the law after it.
    lanes = 4096
    law = CTRL.bind(sr.models.ShipCourse(), batch=lanes)
    steps = 20
    states, lasts = [law.state], [law.last]  # the law before step 0, then after each step
    seen, failures = [], []
    done = threading.Event()

    def monitor():
        while not done.is_set() or len(seen) < 300:
            try:
                seen.append((law.k, law.state, law.last))
            except Exception as e:  # noqa: BLE001 -- any failure of a read is the defect
                failures.append(repr(e))
                return

    t = threading.Thread(target=monitor)
    t.start()
    for k in range(steps):
        law.step(xi_of(k, lanes), reference=REFERENCE)
        states.append(law.state)
        lasts.append(law.last)
    done.set()
    t.join()
    assert failures == []
    # Each read is the law between two steps (steps may complete between the three reads
    # of one row), and the reads never go back: k <= the state's k <= the last step's k.
    order = []
    for k, state, last in seen:
        assert state == states[state["k"]]
        at = [j for j in range(steps + 1) if same(last, lasts[j])]
        assert at, "a last step the law never had between steps"
        order += [k, state["k"], at[0]]
    assert order == sorted(order) and order[-1] <= steps
