"""``tune_distributed`` (issue 24) equals ``tune`` with the same arguments: the same trials,
points, states, objective and constraint values, bit for bit, on a thread pool and on a Dask
cluster of worker processes, whatever the chunking and the batch size; each trial's study is
``monte_carlo`` at its point; a bad argument raises what ``tune`` raises before anything is
submitted. (Cancellation: test_distributed_cancel.py.)"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.distributed import tune_distributed
from smpc_rs.exceptions import ArgumentTypeError, ParameterError

SHIP = sr.models.ShipCourse(ts=1.0)
BOUNDED = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-0.6, u_max=0.6)
SPACE = {"poles": (0.8, 0.97), "gamma": (-0.9, 0.9), "sigma": (0.0, 0.9)}
UNCERTAIN = dict(
    runs=12,
    steps=250,
    trials=14,
    reference=0.2,
    uncertainty={"K": 0.2, "T": 0.2},
    settling_band_abs=0.01,
    constraints={"diverged_fraction": 0.0, "p90:overshoot": 0.2},
)
#: The exact model with no limits: the analysis prunes the unstable points.
EXACT = dict(runs=6, steps=150, trials=12, reference=0.2, disturbance=0.01)
EXACT_SPACE = {"gamma": (-0.95, 0.95), "sigma": (0.0, 0.95)}


@pytest.fixture(scope="module")
def pool():
    with ThreadPoolExecutor(3) as pool:
        yield pool


@pytest.fixture(scope="module")
def client():
    """A Dask cluster of two worker processes (controllers and results cross processes)."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        yield client


def assert_same_tune(far, here):
    """The two tunes' trials agree in everything but the time they took, and so do their studies."""
    a, b = far.trials.to_pandas().drop(columns="seconds"), here.trials.to_pandas().drop(columns="seconds")
    assert a.equals(b), (a, b)
    assert [t.state for t in far.study.trials] == [t.state for t in here.study.trials]
    assert [t.params for t in far.study.trials] == [t.params for t in here.study.trials]
    assert [t.values for t in far.study.trials] == [t.values for t in here.study.trials]
    assert sorted(far.results) == sorted(here.results)
    for number, mc in far.results.items():
        for name, values in mc.metrics.items():
            np.testing.assert_array_equal(values, here.results[number].metrics[name], err_msg=name)
        for name, values in mc.params.items():
            np.testing.assert_array_equal(values, here.results[number].params[name], err_msg=name)
    assert far.objectives == here.objectives and far.constraint_names == here.constraint_names


@pytest.mark.parametrize(
    "parallel, chunk_runs, seed",
    [(1, None, 0), (1, 5, 3), (3, None, 1), (3, 1, 2), (4, 12, 0)],
)
def test_on_a_thread_pool_it_equals_tune(pool, parallel, chunk_runs, seed):
    args = dict(UNCERTAIN, seed=seed, parallel_trials=parallel)
    far = tune_distributed(pool, SHIP, BOUNDED, SPACE, "p95:settling_time", chunk_runs=chunk_runs, **args)
    here = sr.tune(SHIP, BOUNDED, SPACE, "p95:settling_time", threads=1, **args)
    assert_same_tune(far, here)
    assert far.best == here.best and far.controller.params == here.controller.params
    # Every trial's study is monte_carlo at its point (the tuning seed), not only tune's copy.
    for number, mc in far.results.items():
        point = far.study.trials[number].user_attrs["point"]
        study = {k: v for k, v in UNCERTAIN.items() if k not in ("runs", "steps", "trials", "constraints")}
        again = sr.monte_carlo(SHIP, sr.SMPC(**{**BOUNDED.params, **point}), 250, 12, seed=seed, **study)
        np.testing.assert_array_equal(again.metrics["settling_time"], mc.metrics["settling_time"])


@pytest.mark.parametrize("parallel", [1, 4])
def test_pruned_trials_are_pruned_alike_and_never_submitted(parallel):
    submitted = []

    class Counting(ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            submitted.append(args[1].params)  # the controller of each chunk
            return super().submit(fn, *args, **kwargs)

    law = sr.SMPC(lam=[-0.5])
    with Counting(2) as counting:
        far = tune_distributed(
            counting, SHIP, law, EXACT_SPACE, "mean:rms_error", parallel_trials=parallel, chunk_runs=3, **EXACT
        )
    here = sr.tune(SHIP, law, EXACT_SPACE, "mean:rms_error", parallel_trials=parallel, **EXACT)
    assert_same_tune(far, here)
    pruned = [t for t in far.study.trials if t.state.name == "PRUNED"]
    assert pruned and len(pruned) < len(far.study.trials)
    # Two chunks of 3 runs per completed trial; none for a pruned one.
    ran = [t.user_attrs["point"] for t in far.study.trials if t.state.name == "COMPLETE"]
    assert len(submitted) == 2 * len(ran)
    assert all({**law.params, **point} in submitted for point in ran)


def test_a_pareto_front_equals_tunes():
    objectives = ["p95:rms_error", "p95:tv_u"]
    args = dict(UNCERTAIN, trials=10, parallel_trials=2)
    with ThreadPoolExecutor(2) as pool:
        far = tune_distributed(pool, SHIP, BOUNDED, SPACE, objectives, chunk_runs=4, **args)
    here = sr.tune(SHIP, BOUNDED, SPACE, objectives, **args)
    assert_same_tune(far, here)
    assert far.pareto == here.pareto and len(far.pareto) >= 1


def test_on_a_dask_cluster_it_equals_tune(client):
    args = dict(UNCERTAIN, seed=4, parallel_trials=2)
    far = tune_distributed(client, SHIP, BOUNDED, SPACE, "p95:settling_time", chunk_runs=5, **args)
    here = sr.tune(SHIP, BOUNDED, SPACE, "p95:settling_time", **args)
    assert_same_tune(far, here)
    assert far.best == here.best


def test_a_nan_objective_ends_the_tune_as_tune_does(pool):
    # No reference step and no absolute band: settling_time is undefined (NaN).
    args = dict(runs=4, steps=50, trials=3, uncertainty={"K": 0.1})
    with pytest.raises(ParameterError, match="is NaN at a trial") as far:
        tune_distributed(pool, SHIP, BOUNDED, {"gamma": (-0.5, 0.5)}, "mean:settling_time", **args)
    with pytest.raises(ParameterError, match="is NaN at a trial") as here:
        sr.tune(SHIP, BOUNDED, {"gamma": (-0.5, 0.5)}, "mean:settling_time", **args)
    assert str(far.value) == str(here.value)


class Recording:
    """An executor that records what is submitted and runs nothing."""

    def __init__(self):
        self.calls = []

    def submit(self, *args, **kwargs):
        self.calls.append(args)
        raise AssertionError("nothing may be submitted for a bad argument")


@pytest.mark.parametrize(
    "change, cls, message",
    [
        (dict(objective="p95:nonsense"), ParameterError, "objective"),
        (dict(space={"nonsense": (0, 1)}), ParameterError, "space key 'nonsense'"),
        (dict(constraints={"p95:overshoot": "x"}), ArgumentTypeError, "constraints"),
        (dict(trials=0), ParameterError, "trials"),
        (dict(runs=0), ParameterError, "runs"),
        (dict(seed=-1), ParameterError, "seed"),
        (dict(parallel_trials=0), ParameterError, "parallel_trials"),
        (dict(parallel_trials=257), ParameterError, "parallel_trials"),
        (dict(chunk_runs=0), ParameterError, "chunk_runs"),
        (dict(record=[0]), ParameterError, "record"),
        (dict(reference=np.zeros(10)), ParameterError, "reference"),
    ],
)
def test_a_bad_argument_raises_what_tune_raises_before_submitting(change, cls, message):
    args = dict(runs=4, steps=50, trials=2, reference=0.2, objective="mean:rms_error", space={"gamma": (-0.5, 0.5)})
    args.update(change)
    objective, space = args.pop("objective"), args.pop("space")
    executor = Recording()
    with pytest.raises(cls, match=message) as far:
        tune_distributed(executor, SHIP, BOUNDED, space, objective, **args)
    assert executor.calls == []
    if "chunk_runs" not in change:
        with pytest.raises(cls) as here:
            sr.tune(SHIP, BOUNDED, space, objective, **args)
        assert str(far.value) == str(here.value)


def test_an_executor_without_submit_is_named():
    with pytest.raises(ArgumentTypeError, match="executor"):
        tune_distributed(object(), SHIP, BOUNDED, {"gamma": (-0.5, 0.5)}, "mean:rms_error", 4, 50, trials=2)
