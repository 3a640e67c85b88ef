"""The distributed helpers (``tune_distributed`` too) cancel what they submitted (issue 25):
on the first chunk that raises (in any order) and on ``KeyboardInterrupt``, every chunk not
started never starts, the call returns without waiting for the running ones, and a
Dask-like executor is asked to ``cancel`` the unfinished futures."""

import os
import signal
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor

import pytest
from hostile import examples, seeds
from hypothesis import given, settings

import smpc_rs as sr
import smpc_rs.distributed as dist
from smpc_rs.tuning import _optuna

_optuna()  # imported before a test's timer starts (the interrupt test's 0.3 s)

PLANT, CTRL = sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5)


class Chunks:
    """Stands in for ``monte_carlo`` in the tasks: records each chunk's start and end; the
    chunk at ``failing`` (a ``first_run``) raises at once, the others wait for ``release``
    and then run the real study."""

    def __init__(self, failing=None):
        self.failing = failing
        self.release = threading.Event()
        self.lock = threading.Lock()
        self.started, self.running = [], set()

    def __call__(self, plant, controller, steps, runs, first_run=0, **kwargs):
        with self.lock:
            self.started.append(first_run)
            self.running.add(first_run)
        try:
            if first_run == self.failing:
                raise sr.ParameterError(f"chunk {first_run} failed", "chunk", None, first_run)
            assert self.release.wait(30), "never released"
            return sr.monte_carlo(plant, controller, steps, runs, first_run=first_run, **kwargs)
        finally:
            with self.lock:
                self.running.discard(first_run)


def calls(kind: str):
    """A helper call of 8 chunks of 2 runs (the sweep: 2 points of 4 chunks; the tune: one
    batch of 2 trials of 4 chunks, their points stable so that neither is pruned)."""
    if kind == "monte_carlo":
        return lambda ex: dist.monte_carlo_distributed(ex, PLANT, CTRL, 20, 16, chunk_runs=2)
    if kind == "tune":
        space = {"gamma": (0.1, 0.4)}
        return lambda ex: dist.tune_distributed(
            ex, PLANT, CTRL, space, "mean:rms_error", 8, 20, trials=2, parallel_trials=2, chunk_runs=2
        )
    return lambda ex: dist.sweep_distributed(ex, PLANT, CTRL, {"gamma": [0.1, 0.2]}, 8, 20, chunk_runs=2)


KINDS = ["monte_carlo", "sweep", "tune"]


@settings(max_examples=examples(40))
@given(seeds())
def test_the_first_chunk_to_raise_cancels_the_rest(monkeypatch, rng):
    kind = KINDS[int(rng.integers(len(KINDS)))]
    workers = int(rng.integers(1, 4))
    # Which chunk fails: one of those the pool starts first (the others would wait forever).
    failing = 2 * int(rng.integers(workers)) % 8
    chunks = Chunks(failing=failing)
    monkeypatch.setattr(dist, "monte_carlo", chunks)
    pool = ThreadPoolExecutor(workers)
    submitted = []
    real_submit = pool.submit

    def submit(*args, **kwargs):
        submitted.append(real_submit(*args, **kwargs))
        return submitted[-1]

    pool.submit = submit
    try:
        with pytest.raises(sr.ParameterError, match=f"chunk {failing} failed"):
            calls(kind)(pool)
        # Returned while the other started chunks still wait: the call did not wait for them.
        assert len(chunks.running) == min(workers, 8) - 1 or len(chunks.started) > workers
        assert all(f.cancelled() or f.running() or f.done() for f in submitted)
    finally:
        chunks.release.set()
        pool.shutdown(wait=True)
    # Only chunks started before the cancel ran: one per worker, plus at most the one the
    # failing chunk's worker took up before the cancel reached it.
    assert len(chunks.started) <= workers + 1, chunks.started
    assert sum(f.cancelled() for f in submitted) >= 8 - workers - 1
    assert not chunks.running


@pytest.mark.parametrize("kind", KINDS)
def test_keyboard_interrupt_cancels_every_chunk_not_started(monkeypatch, kind):
    chunks = Chunks()
    monkeypatch.setattr(dist, "monte_carlo", chunks)
    pool = ThreadPoolExecutor(2)
    submitted = []
    real_submit = pool.submit
    pool.submit = lambda *a, **k: submitted.append(real_submit(*a, **k)) or submitted[-1]
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            calls(kind)(pool)
        waited = time.monotonic() - start
        assert sorted(chunks.running) == sorted(chunks.started) and len(chunks.started) == 2
        assert [f.cancelled() for f in submitted] == [False, False] + [True] * 6
    finally:
        timer.cancel()
        chunks.release.set()
        pool.shutdown(wait=True)
    assert len(chunks.started) == 2, "no cancelled chunk started"
    assert waited < 25, "the interrupt came before the running chunks were released"


class DaskLike:
    """A ``submit`` executor with Dask's ``cancel(futures)``, running tasks on a thread pool."""

    def __init__(self, workers):
        self.pool = ThreadPoolExecutor(workers)
        self.cancelled = []

    def submit(self, fn, *args, **kwargs):
        inner = self.pool.submit(fn, *args, **kwargs)
        outer = Future()  # not a concurrent.futures future of the pool: awaited in order
        inner.add_done_callback(
            lambda f: outer.set_exception(f.exception()) if f.exception() else outer.set_result(f.result())
        )
        return Wrapped(outer)

    def cancel(self, futures):
        self.cancelled.append(list(futures))


class Wrapped:
    """A future that is not a ``concurrent.futures.Future`` (as Dask's are not)."""

    def __init__(self, future):
        self.future = future

    def result(self):
        return self.future.result()

    def done(self):
        return self.future.done()


@pytest.mark.parametrize("kind", KINDS)
def test_an_executor_with_cancel_is_asked_to_cancel_the_unfinished(monkeypatch, kind):
    chunks = Chunks(failing=0)
    monkeypatch.setattr(dist, "monte_carlo", chunks)
    ex = DaskLike(2)
    try:
        with pytest.raises(sr.ParameterError, match="chunk 0 failed"):
            calls(kind)(ex)
        assert len(ex.cancelled) == 1
        # Every future but the failed one is unfinished (they wait for release): all cancelled.
        assert len(ex.cancelled[0]) == 7 and all(not f.done() for f in ex.cancelled[0])
    finally:
        chunks.release.set()
        ex.pool.shutdown(wait=True)


def test_nothing_is_cancelled_when_every_chunk_succeeds(monkeypatch):
    ex = DaskLike(2)
    try:
        got = dist.monte_carlo_distributed(ex, PLANT, CTRL, 20, 16, chunk_runs=2)
    finally:
        ex.pool.shutdown(wait=True)
    assert ex.cancelled == []
    direct = sr.monte_carlo(PLANT, CTRL, 20, 16)
    assert (got.metrics["rms_error"] == direct.metrics["rms_error"]).all()
