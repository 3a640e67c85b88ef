"""A ``PythonPlant`` is evaluated for live runs only (issue 16, defect 8): not for the spare
lanes of a partial batch, not for a run after it stopped, and never at a state beyond the
divergence threshold; an exception from a live run stops the call with its traceback."""

import math
import traceback

import numpy as np
import pytest

import smpc_rs as sr

SHIP_PARAMS = {"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0}
SHIP_EXPR = sr.models.Expression(
    2,
    0,
    f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
    g="ts^2*K/T",
    dgain="-ts^2*K/T",
    params=SHIP_PARAMS,
)
CTRL = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
RUN = dict(reference=0.1, x0=[-0.05, 0.0], disturbance=0.05)


class Counted:
    """The ship's equations as Python callables (the same operations as ``SHIP_EXPR``),
    counting their calls."""

    def __init__(self):
        self.calls = {"f": 0, "g": 0, "dgain": 0}

    def f(self, x, eta, p):
        self.calls["f"] += 1
        ts, T, alpha = p["ts"], p["T"], p["alpha"]
        d = x[1] - x[0]
        return (ts / T - 1) * x[0] + (2 - ts / T) * x[1] - alpha / (T * ts) * (d * d * d)

    def g(self, x, eta, p):
        self.calls["g"] += 1
        return p["ts"] ** 2 * p["K"] / p["T"]

    def dgain(self, p):
        self.calls["dgain"] += 1
        return -(p["ts"] ** 2) * p["K"] / p["T"]

    def plant(self):
        return sr.models.PythonPlant(2, 0, f=self.f, g=self.g, dgain=self.dgain, params=SHIP_PARAMS)


@pytest.mark.parametrize("runs", [1, 3, 33])
def test_each_live_run_is_evaluated_once_per_step(runs):
    steps = 40
    counted = Counted()
    mc = sr.monte_carlo(counted.plant(), CTRL, steps, runs, uncertainty={"K": 0.1}, **RUN)
    assert not mc.metrics["diverged"].any()
    # Per run and step: f and g once for the plant's step and once for the law's model (the
    # same plant); dgain once per run and once for the nominal plant. The spare lanes of a
    # batch of 32 cost nothing (runs=1 was 32 times this).
    assert counted.calls == {"f": 2 * steps * runs, "g": 2 * steps * runs, "dgain": runs + 1}
    # With an Expression as the law's model, only the plant's step calls Python.
    counted = Counted()
    sr.monte_carlo(counted.plant(), CTRL, steps, runs, uncertainty={"K": 0.1}, model=SHIP_EXPR, **RUN)
    assert counted.calls == {"f": steps * runs, "g": steps * runs, "dgain": runs + 1}
    counted = Counted()
    sr.simulate(counted.plant(), CTRL, steps, **RUN)
    assert counted.calls == {"f": 2 * steps, "g": 2 * steps, "dgain": 2}


def test_results_are_the_expression_twins_bit_for_bit():
    counted = Counted()
    args = dict(steps=300, runs=40, uncertainty={"K": 0.2, "T": 0.1}, record=[0, 39], seed=4, **RUN)
    py = sr.monte_carlo(counted.plant(), CTRL, **args)
    ex = sr.monte_carlo(SHIP_EXPR, CTRL, **args)
    for name in ("rms_error", "tv_u", "max_abs_u", "hf_share", "diverged_at"):
        np.testing.assert_array_equal(py.metrics[name], ex.metrics[name])
    np.testing.assert_array_equal(py.params["K"], ex.params["K"])
    for run in (0, 39):
        np.testing.assert_array_equal(py.trajectories[run].u, ex.trajectories[run].u)


# x1(k+1) = 2 x1(k) + 1e-9 u(k), |u| <= 1: from x1(0) = x0 the state is 2^k x0 (the input
# cannot hold it), beyond the threshold 100 first at the step k with 2^k |x0| > 100. The drift
# is written with a term that is 0 wherever exp(7 x1) is a double (for |x1| <= 100), which
# Python's math.exp refuses with OverflowError beyond (7 x 128 > 709.8).
DOUBLING_F = "2*x1 + 0*exp(7*x1)"
DOUBLING_EXPR = sr.models.Expression(1, 0, f=DOUBLING_F, g="1e-9")
BOUNDED = sr.SMPC(lam=[], gamma=0.0, sigma=0.0, u_min=-1.0, u_max=1.0)
THRESHOLD = dict(divergence_threshold=100.0)


def doubling_python(calls):
    def f(x, eta, p):
        calls.append(x[0])
        return 2 * x[0] + 0 * math.exp(7 * x[0])

    return sr.models.PythonPlant(1, 0, f=f, g=lambda x, eta, p: 1e-9)


def first_step_beyond(x0, threshold=100.0):
    """The closed form's first step with |2^k x0| > threshold."""
    return next(k for k in range(2000) if abs(2.0**k * x0) > threshold)


def test_a_run_that_stopped_is_not_evaluated_again():
    calls = []
    res = sr.simulate(doubling_python(calls), BOUNDED, 30, x0=[1.0], **THRESHOLD)
    twin = sr.simulate(DOUBLING_EXPR, BOUNDED, 30, x0=[1.0], **THRESHOLD)
    assert first_step_beyond(1.0) == 7
    assert (
        (res.diverged_at, res.diverged_reason)
        == (twin.diverged_at, twin.diverged_reason)
        == (7, "|xi| above threshold")
    )
    np.testing.assert_array_equal(res.y, twin.y)
    np.testing.assert_array_equal(res.u, twin.u)
    # Steps 0 .. 6: the law's model and the plant's step, at states inside the threshold.
    assert len(calls) == 14 and max(map(abs, calls)) <= 100.0
    np.testing.assert_allclose(res.y[:7], 2.0 ** np.arange(7), rtol=1e-8)
    assert np.all(np.isnan(res.y[7:]))


def test_a_study_whose_runs_stop_at_different_steps_reports_each_step():
    x0_spread, runs, steps = 0.9, 70, 12
    calls = []
    args = dict(steps=steps, runs=runs, x0=[0.0], x0_spread=x0_spread, seed=9, record=[0, 69], **THRESHOLD)
    py = sr.monte_carlo(doubling_python(calls), BOUNDED, **args)
    ex = sr.monte_carlo(DOUBLING_EXPR, BOUNDED, **args)
    np.testing.assert_array_equal(py.metrics["diverged_at"], ex.metrics["diverged_at"])
    np.testing.assert_array_equal(py.metrics["rms_error"], ex.metrics["rms_error"])
    assert list(py.metrics["diverged_reason"]) == list(ex.metrics["diverged_reason"])
    x0 = np.array([py.trajectories[i].y[0] for i in (0, 69)])
    for run, start in zip((0, 69), x0):
        want = first_step_beyond(start)
        got = py.metrics["diverged_at"][run]
        assert got == (want if want < steps else -1)
        np.testing.assert_array_equal(py.trajectories[run].y, ex.trajectories[run].y)
    stopped = py.metrics["diverged"]
    assert 0 < stopped.sum() < runs, "some runs stop, at different steps, and some do not"
    assert len(set(py.metrics["diverged_at"][stopped])) > 2
    # Each run is evaluated twice per step it ran (model and plant), never beyond the threshold.
    ran = np.where(stopped, py.metrics["diverged_at"], steps)
    assert len(calls) == 2 * ran.sum() and max(map(abs, calls)) <= 100.0


def test_an_exception_from_a_live_run_stops_the_call_with_its_traceback():
    def f(x, eta, p):
        if x[0] > 20.0:
            raise ArithmeticError(f"f refuses x1 = {x[0]}")
        return 2 * x[0]

    plant = sr.models.PythonPlant(1, 0, f=f, g=lambda x, eta, p: 1e-9)
    with pytest.raises(ArithmeticError, match=r"f refuses x1 = 31\.99") as info:
        sr.monte_carlo(plant, BOUNDED, 30, 5, x0=[1.0], **THRESHOLD)
    frames = [frame.name for frame in traceback.extract_tb(info.value.__traceback__)]
    assert frames[-1] == "f", frames
    with pytest.raises(ArithmeticError, match=r"f refuses x1 = 31\.99"):
        sr.simulate(plant, BOUNDED, 30, x0=[1.0], **THRESHOLD)
