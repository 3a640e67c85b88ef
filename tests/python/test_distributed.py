"""Chunks on a process pool equal one monte_carlo call, bit for bit; everything pickles."""

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.distributed import concat, monte_carlo_distributed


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


def assert_same(a, b):
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)
    for k in a.params:
        np.testing.assert_array_equal(a.params[k], b.params[k], err_msg=k)
    assert sorted(a.trajectories) == sorted(b.trajectories)
    for i in a.trajectories:
        np.testing.assert_array_equal(a.trajectories[i].u, b.trajectories[i].u)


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


def test_chunks_on_a_spawned_process_pool_equal_one_call():
    args = study_args()
    whole = sr.monte_carlo(**args)
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        parts = monte_carlo_distributed(pool, chunk_runs=16, threads=1, **args)
    assert_same(parts, whole)
    with ThreadPoolExecutor(max_workers=3) as pool:
        assert_same(monte_carlo_distributed(pool, chunk_runs=9, **args), whole)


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


def test_on_a_dask_cluster():
    from distributed import Client, LocalCluster

    args = study_args()
    whole = sr.monte_carlo(**args)
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        parts = monte_carlo_distributed(client, chunk_runs=20, threads=1, **args)
    assert_same(parts, whole)
