"""A PythonPlant's exceptions belong to the call that raised them: not to a concurrent
call on another thread, not to a with_params copy, not to a later call."""

import math
import threading

import numpy as np
import pytest

import smpc_rs as sr

CTRL = sr.SMPC(lam=[-0.5], gamma=0.4, sigma=0.3)


def f_failing_for_bad(x, eta, p):
    if p["bad"] == 1.0 and x[0] > 0.05:
        raise RuntimeError("the bad copy's model failed")
    return 0.5 * x[1] + 0.1 * math.sin(x[0])


def plants():
    plant = sr.models.PythonPlant(2, 0, f=f_failing_for_bad, g=lambda x, e, p: 1.0, params={"bad": 0.0})
    return plant, plant.with_params(bad=1.0)


def test_a_failing_copy_on_another_thread_leaves_a_good_call_alone():
    # The bad copy's Monte Carlo study keeps running (its later runs flagged) for a while
    # after its first exception; meanwhile the good plant's simulations run on another
    # thread. Each call must see only its own exceptions.
    plant, bad_plant = plants()
    reference = sr.simulate(plant, CTRL, 1000, reference=0.1, x0=[0.0, 0.0])
    assert not reference.diverged
    good_out, bad_out = [], []

    def good():
        for _ in range(20):
            try:
                good_out.append(sr.simulate(plant, CTRL, 1000, reference=0.1, x0=[0.0, 0.0]))
            except Exception as exc:  # noqa: BLE001 - recorded and asserted on below
                good_out.append(exc)

    def bad():
        for _ in range(20):
            try:
                sr.monte_carlo(bad_plant, CTRL, 200, 20, reference=0.1, x0=[0.0, 0.0])
                bad_out.append("returned")
            except RuntimeError as exc:
                bad_out.append(str(exc))

    threads = [threading.Thread(target=good), threading.Thread(target=bad)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert bad_out == ["the bad copy's model failed"] * 20
    for res in good_out:
        assert isinstance(res, sr.SimulationResult), res
        assert not res.diverged
        np.testing.assert_array_equal(res.u, reference.u)


def test_point_evaluations_raise_and_leave_no_stale_exception():
    calls = []

    def f(x, eta, p):
        calls.append(x[0])
        return 1.0 / x[0]

    def p(x, eta, params):
        return [1.0 / x[0] + eta[0]]

    def dgain(params):
        return 1.0 / params["c"]

    plant = sr.models.PythonPlant(2, 1, f=f, g=lambda x, e, q: 2.0, p=p, dgain=dgain, params={"c": 4.0})
    for _ in range(2):  # the second time round shows nothing stale is left behind
        with pytest.raises(ZeroDivisionError):
            plant.drift_gain([0.0, 1.0], [0.5])
        assert plant.drift_gain([4.0, 1.0], [0.5]) == (0.25, 2.0)
        with pytest.raises(ZeroDivisionError):
            plant.internal([0.0, 1.0], [0.5])
        assert plant.internal([2.0, 1.0], [0.5]) == [1.0]
    assert calls == [0.0, 4.0, 0.0, 4.0]
    assert plant.disturbance_gain == 0.25
    zero_c = plant.with_params(c=0.0)
    with pytest.raises(ZeroDivisionError):
        zero_c.disturbance_gain  # noqa: B018 - the property raises
    assert plant.disturbance_gain == 0.25
    # A simulation after the failed evaluations runs and raises nothing.
    res = sr.simulate(plant, CTRL, 50, reference=0.1, x0=[1.0, 1.0], eta0=[0.0])
    assert not res.diverged


def test_a_with_params_copy_keeps_its_exceptions():
    plant, bad_plant = plants()
    with pytest.raises(RuntimeError, match="the bad copy's model failed"):
        bad_plant.drift_gain([0.1, 0.0])
    # the original, used after the copy failed, runs normally
    res = sr.simulate(plant, CTRL, 100, reference=0.1, x0=[0.0, 0.0])
    assert not res.diverged
    with pytest.raises(RuntimeError, match="the bad copy's model failed"):
        sr.simulate(bad_plant, CTRL, 100, reference=0.1, x0=[0.0, 0.0])
    # as the model the controller believes, too
    with pytest.raises(RuntimeError, match="the bad copy's model failed"):
        sr.simulate(plant, CTRL, 100, reference=0.1, x0=[0.0, 0.0], model=bad_plant)
    assert not sr.simulate(plant, CTRL, 100, reference=0.1, x0=[0.0, 0.0], model=plant).diverged


def test_nested_simulations_within_the_limit_run():
    # A callable may run a (shallow) simulation of another PythonPlant: an inner model.
    inner = sr.models.PythonPlant(2, 0, f=lambda x, e, p: 0.5 * x[1], g=lambda x, e, p: 1.0)
    inner_u = sr.simulate(inner, CTRL, 5, reference=0.1, x0=[0.0, 0.0]).u

    def f(x, eta, p):
        np.testing.assert_array_equal(sr.simulate(inner, CTRL, 5, reference=0.1, x0=[0.0, 0.0]).u, inner_u)
        return 0.5 * x[1]

    outer = sr.models.PythonPlant(2, 0, f=f, g=lambda x, e, p: 1.0)
    res = sr.simulate(outer, CTRL, 20, reference=0.1, x0=[0.0, 0.0])
    np.testing.assert_array_equal(res.u, sr.simulate(inner, CTRL, 20, reference=0.1, x0=[0.0, 0.0]).u)
