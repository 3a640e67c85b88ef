"""Chunks on a process pool or a Dask cluster equal one monte_carlo (or sweep) call, bit for
bit, with array arguments too; a bad argument raises what the local call raises, before
anything is submitted; everything pickles."""

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

import smpc_rs as sr
from smpc_rs.distributed import concat, monte_carlo_distributed, sweep_distributed


@pytest.fixture(scope="module")
def pool():
    """Two spawned worker processes (a forked child would inherit a dead rayon pool)."""
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield pool


@pytest.fixture(scope="module")
def client():
    """A Dask cluster of two worker processes: arguments and results cross process
    boundaries through Dask's serialization (pickle protocol 5, out-of-band buffers)."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        yield client


def study_args():
    return dict(
        plant=sr.models.ShipCourse(),
        controller=sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-1e4, u_max=1e4),
        steps=300,
        runs=70,
        x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.01) + sr.disturbance.Sine(0.01, 50),
        uncertainty={"K": 0.2, "T": sr.uncertainty.Normal(0.05)},
        seed=5,
        record=[3, 40],
    )


def array_study_args(steps=200):
    """Every array argument: a reference of steps + r samples, x0 and its spread, a disturbance
    of sampled processes on the matched and a chain channel, plus measurement noise."""
    k = np.arange(steps + 2)
    return dict(
        plant=sr.models.ShipCourse(),
        controller=sr.SMPC(lam=[-0.5], gamma=0.3, sigma=0.5),
        steps=steps,
        runs=48,
        reference=0.1 * np.sin(2 * np.pi * k / 150),
        x0=np.array([-0.05, 0.0]),
        x0_spread=np.array([0.01, 0.002]),
        disturbance=sr.disturbance.Sequence(0.05 + 0.02 * np.cos(2 * np.pi * k[:steps] / 37))
        + sr.disturbance.Sequence(1e-4 * np.sin(k[:steps]), channel=("x", 1))
        + sr.disturbance.Gaussian(0.0, 0.005),
        measurement_noise=1e-4,
        uncertainty={"K": 0.2},
        seed=11,
        record=[2, 30, 47],
    )


def assert_same(a, b):
    assert (a.first_run, a.runs, a.seed, a.transient) == (b.first_run, b.runs, b.seed, b.transient)
    assert sorted(a.metrics) == sorted(b.metrics) and sorted(a.params) == sorted(b.params)
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)
    for k in a.params:
        np.testing.assert_array_equal(a.params[k], b.params[k], err_msg=k)
    assert sorted(a.trajectories) == sorted(b.trajectories)
    for i in a.trajectories:
        for field in ("y", "u", "s", "x", "d", "y_ref"):
            np.testing.assert_array_equal(getattr(a.trajectories[i], field), getattr(b.trajectories[i], field))


def assert_same_sweep(a, b):
    assert a.points == b.points and a.uncertain == b.uncertain and len(a.results) == len(b.results)
    for x, y in zip(a.results, b.results):
        assert_same(x, y)
    pd.testing.assert_frame_equal(a.to_pandas(), b.to_pandas())
    pd.testing.assert_frame_equal(a.aggregate(), b.aggregate())


def test_objects_pickle():
    for obj in (
        sr.models.ShipCourse(K=0.07),
        sr.models.InternalBenchmark(),
        sr.models.Expression(2, 1, f="a*x1 + eta1", g="1", p=["0.5*eta1"], params={"a": 0.2}),
        sr.SMPC(lam=[-0.5], gamma=-0.3, sigma=0.2, weight=0.1, u_min=-1.0),
        sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.1, ts=0.1),
        sr.BoundaryLayerSMC(lam=[-0.5], q=2.0, eps=0.1, ts=0.1, phi=0.01),
    ):
        back = pickle.loads(pickle.dumps(obj))
        assert type(back) is type(obj) and repr(back) == repr(obj)


def test_chunks_on_a_spawned_process_pool_equal_one_call(pool):
    args = study_args()
    whole = sr.monte_carlo(**args)
    assert_same(monte_carlo_distributed(pool, chunk_runs=16, threads=1, **args), whole)
    with ThreadPoolExecutor(max_workers=3) as threads:
        assert_same(monte_carlo_distributed(threads, chunk_runs=9, **args), whole)


def test_concat_checks_contiguity():
    args = study_args()
    a = sr.monte_carlo(**{**args, "runs": 10, "record": []})
    c = sr.monte_carlo(**{**args, "runs": 10, "first_run": 20, "record": []})
    with pytest.raises(
        sr.MismatchError,
        match=r"consecutive chunks of one study: runs \[0, 10\) are followed by a chunk starting at 20",
    ):
        concat([a, c])
    with pytest.raises(
        sr.ArgumentTypeError, match=r"executor must be an object with a submit\(fn, \*args, \*\*kwargs\) method"
    ):
        monte_carlo_distributed(object(), **args)


def test_on_a_dask_cluster(client):
    args = study_args()
    assert_same(monte_carlo_distributed(client, chunk_runs=20, threads=1, **args), sr.monte_carlo(**args))


def test_array_arguments_on_a_dask_cluster(client):
    """Arrays reach the workers in buffers at arbitrary addresses (most of them not 8-byte
    aligned), which the core refused before; the results come back the same way."""
    args = array_study_args()
    whole = sr.monte_carlo(**args)
    assert not whole.metrics["diverged"].any() and np.ptp(whole.metrics["rms_error"]) > 0
    # eight chunks, each with its own copy of every array; the last chunk is partial
    parts = monte_carlo_distributed(client, chunk_runs=7, threads=1, **args)
    assert_same(parts, whole)
    for i in args["record"]:
        np.testing.assert_equal(parts.trajectories[i].metrics(), whole.trajectories[i].metrics())  # NaN == NaN
    # plain arrays as the disturbance and the reference, the paper's 1000-step study of the issue
    plain = dict(
        plant=args["plant"],
        controller=args["controller"],
        steps=1000,
        runs=40,
        reference=np.full(1002, 0.1),
        disturbance=np.linspace(0.0, 0.05, 1000),
        uncertainty={"T": 0.1},
    )
    assert_same(monte_carlo_distributed(client, chunk_runs=5, threads=1, **plain), sr.monte_carlo(**plain))


def sweep_args():
    a = array_study_args(steps=150)
    return dict(
        plant=a["plant"],
        controller=a["controller"],
        grid={"gamma": [-0.5, 0.0, 0.5], "uncertainty.K": [0.1, sr.uncertainty.Normal(0.05)]},
        runs=24,
        steps=150,
        uncertainty={"T": 0.1},
        reference=a["reference"],
        x0=a["x0"],
        disturbance=a["disturbance"],
        seed=2,
        record=[1, 23],
    )


def test_sweep_on_a_dask_cluster_equals_sweep(client):
    args = sweep_args()
    local = sr.sweep(**args)
    assert len(local.points) == 6 and local.uncertain == ("uncertainty.K",)
    assert_same_sweep(sweep_distributed(client, chunk_runs=10, threads=1, **args), local)


def test_sweep_on_a_process_pool_equals_sweep(pool, capsys):
    args = sweep_args()
    local = sr.sweep(**args)
    # the default split: 6 points x 24 runs in 8 tasks, at most one per point
    assert_same_sweep(sweep_distributed(pool, threads=1, progress=True, **args), local)
    assert "144/144" in capsys.readouterr().err  # the bar counted every run as the chunks arrived
    with ThreadPoolExecutor(max_workers=2) as threads:
        assert_same_sweep(
            sweep_distributed(threads, chunk_runs=5, first_run=100, **{**args, "record": []}),
            sr.sweep(**{**args, "record": []}, first_run=100),
        )


class NoSubmit:
    """An executor that must not be used: the checks come before any submit."""

    def submit(self, *args, **kwargs):
        raise AssertionError("a task was submitted for a call that should have been refused")


def raised(fn, *args, **kwargs):
    with pytest.raises(Exception) as info:
        fn(*args, **kwargs)
    return info.value


def assert_same_error(local, distributed):
    assert type(distributed) is type(local)
    assert str(distributed) == str(local) and distributed.args == local.args
    assert vars(distributed) == vars(local)  # ParameterError's name, allowed, value


MONTE_CARLO_ERRORS = [
    {"record": [3, 70]},  # runs = 70: past the last run (was silently dropped)
    {"first_run": 5, "record": [4]},  # before the first run (was silently dropped)
    {"record": [-1]},
    {"steps": 0},
    {"runs": 0},
    {"first_run": 2**64 - 10},
    {"transient": 300},
    {"reference": np.zeros(10)},
    {"x0": [0.0]},
    {"x0": np.zeros((2, 2))},
    {"uncertainty": {"Q": 0.1}},
    {"disturbance": sr.disturbance.Constant(0.1, channel=("x", 5))},
    {"hf_cutoff": 0.7},
    {"threads": 0},
    {"seed": "1"},
    {"controller": sr.SMPC(lam=[-0.5, 0.1])},
    {"plant": "ship"},
]


@pytest.mark.parametrize("bad", MONTE_CARLO_ERRORS, ids=lambda bad: ",".join(bad))
def test_a_bad_argument_raises_what_monte_carlo_raises_before_submitting(bad):
    args = {**study_args(), **bad}
    assert_same_error(raised(sr.monte_carlo, **args), raised(monte_carlo_distributed, NoSubmit(), **args))


SWEEP_ERRORS = [
    {"grid": {}},
    {"grid": [("gamma", [0.1])]},
    {"grid": {"nope": [1.0]}},
    {"grid": {"gamma": []}},
    {"grid": {"gamma": [0.0, 5.0]}},  # the second point's controller is refused
    {"grid": {"lam": [[-0.5], [-0.5, 0.1]]}},  # the second point's lam does not fit the ship
    {"grid": {"gamma": [0.0], "uncertainty.K": [0.1, -0.3]}},  # the second point's uncertainty level
    {"record": [10]},
    {"reference": np.zeros(10)},
    {"seed": -1},
    {"controller": object()},
]


@pytest.mark.parametrize("bad", SWEEP_ERRORS, ids=lambda bad: ",".join(bad) + ":" + repr(bad)[:40])
def test_a_bad_argument_raises_what_sweep_raises_before_submitting(bad):
    args = {
        "plant": sr.models.ShipCourse(),
        "controller": sr.SMPC(lam=[-0.5]),
        "grid": {"gamma": [0.0, 0.5]},
        "runs": 10,
        "steps": 100,
        "x0": [-0.05, 0.0],
        **bad,
    }
    assert_same_error(raised(sr.sweep, **args), raised(sweep_distributed, NoSubmit(), **args))
