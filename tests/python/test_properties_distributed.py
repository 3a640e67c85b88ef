"""Property suite of the distributed helpers (``smpc_rs.distributed``): generated studies and
sweeps, split in chunks of a generated size over a thread pool, equal the local call bit for
bit; with hostile arguments they raise exactly what the local call raises, before anything
is submitted. (Worker processes and Dask clusters: ``test_distributed.py``.)"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from hostile import property_test, seeds
from test_properties_runs import (
    hostile_monte_carlo_case,
    hostile_sweep_case,
    monte_carlo_case,
    sweep_case,
)

import smpc_rs as sr
from smpc_rs.distributed import monte_carlo_distributed, sweep_distributed

POOL = ThreadPoolExecutor(max_workers=2)


class Counting:
    """The pool, counting what is submitted to it."""

    def __init__(self) -> None:
        self.submitted = 0

    def submit(self, fn, *args, **kwargs):
        self.submitted += 1
        return POOL.submit(fn, *args, **kwargs)


def result_or_error(call):
    try:
        return call()
    except (TypeError, ValueError, MemoryError) as exc:
        return exc


def assert_same_error(spread, local, executor: Counting) -> None:
    """The distributed call raised what the local call raised, and submitted nothing."""
    assert type(spread) is type(local), f"{type(spread).__name__}: {spread} vs {type(local).__name__}: {local}"
    assert str(spread) == str(local) and spread.args == local.args
    for attr in ("name", "allowed", "value"):
        # repr: a NaN value equals itself there
        assert repr(getattr(spread, attr, None)) == repr(getattr(local, attr, None)), attr
    assert executor.submitted == 0


def assert_same_study(spread, local) -> None:
    assert (spread.first_run, spread.seed, spread.transient) == (local.first_run, local.seed, local.transient)
    assert spread.metrics.keys() == local.metrics.keys() and spread.params.keys() == local.params.keys()
    for name in local.metrics:
        np.testing.assert_array_equal(spread.metrics[name], local.metrics[name], err_msg=name)
    for name in local.params:
        np.testing.assert_array_equal(spread.params[name], local.params[name], err_msg=name)
    assert sorted(spread.trajectories) == sorted(local.trajectories)
    for i, tr in local.trajectories.items():
        for series in ("x", "eta", "u", "s", "s_bar", "d"):
            np.testing.assert_array_equal(getattr(spread.trajectories[i], series), getattr(tr, series), err_msg=series)


@property_test("distributed", 700, seeds().map(monte_carlo_case), seeds())
def test_a_study_in_chunks_is_the_local_study(case, rng):
    kwargs, _, _ = case
    chunk_runs = int(rng.integers(1, kwargs["runs"] + 1))
    executor = Counting()
    spread = monte_carlo_distributed(executor, chunk_runs=chunk_runs, **kwargs)
    assert executor.submitted == -(-kwargs["runs"] // chunk_runs)
    assert_same_study(spread, sr.monte_carlo(**kwargs))


@property_test("distributed", 600, hostile_monte_carlo_case(), seeds())
def test_a_hostile_study_raises_what_monte_carlo_raises(case, rng):
    kwargs, _ = case
    local = result_or_error(lambda: sr.monte_carlo(**kwargs))
    executor = Counting()
    spread = result_or_error(lambda: monte_carlo_distributed(executor, chunk_runs=int(rng.integers(1, 4)), **kwargs))
    if isinstance(local, Exception):
        assert_same_error(spread, local, executor)
    else:
        assert not isinstance(spread, Exception), spread
        assert_same_study(spread, local)


@property_test("distributed", 400, seeds().map(sweep_case), seeds())
def test_a_sweep_in_chunks_is_the_local_sweep(case, rng):
    executor = Counting()
    spread = sweep_distributed(executor, chunk_runs=int(rng.integers(1, case["runs"] + 1)), **case)
    local = sr.sweep(**case)
    assert spread.points == local.points and spread.uncertain == local.uncertain
    for a, b in zip(spread.results, local.results):
        assert_same_study(a, b)


@property_test("distributed", 400, hostile_sweep_case(), seeds())
def test_a_hostile_sweep_raises_what_sweep_raises(case, rng):
    kwargs, _ = case
    local = result_or_error(lambda: sr.sweep(**kwargs))
    executor = Counting()
    spread = result_or_error(lambda: sweep_distributed(executor, chunk_runs=int(rng.integers(1, 4)), **kwargs))
    if isinstance(local, Exception):
        assert_same_error(spread, local, executor)
    else:
        assert not isinstance(spread, Exception), spread
        assert spread.points == local.points
        for a, b in zip(spread.results, local.results):
            assert_same_study(a, b)
