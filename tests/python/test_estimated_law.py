"""The law on the EKF's estimate (docs/theory.md, section 16): the step API's
``bind(model, estimator=ekf)`` against a plain NumPy EKF and the oracle law step by step,
``simulate``/``monte_carlo`` against the step API fed their outputs (bit for bit), the
estimation-error metrics against a replay, offset-free tracking through the disturbance
state, and every bad input's message."""

from __future__ import annotations

import numpy as np
import pytest
from oracle import NumpyShipEKF, SmpcLaw
from oracle import ship as oracle_ship

import smpc_rs as sr
from smpc_rs.estimation import EKF
from smpc_rs.exceptions import ArgumentTypeError, MismatchError, SmpcError
from smpc_rs.models import InternalBenchmark, ShipCourse, StateSpace

TS, T, K, ALPHA = 0.1, 114.64, 0.063, 30.0
SHIP = ShipCourse(ts=TS)
LAM = [-float(np.exp(-TS / 20.0))]  # a 20 s surface
GYRO = np.radians(0.05)  # the gyrocompass's noise std
Q = np.diag([1e-10, 1e-8, 1e-8])
P0 = np.diag([1e-4, 1e-4, 1e-2])


def ship_ekf(model=SHIP, q=Q):
    return EKF(model, q, GYRO**2, x0=[0.0, 0.0], p0=P0)


def paper_law(**kw):
    return sr.SMPC(lam=LAM, gamma=0.0, sigma=0.5, u_min=-0.6, u_max=0.6, **kw)


def test_the_bound_law_is_a_numpy_ekf_and_the_oracle_law_step_by_step():
    law = paper_law().bind(SHIP, estimator=ship_ekf())
    ref = NumpyShipEKF(TS, T, K, ALPHA, Q, np.array([[GYRO**2]]), [0.0, 0.0, 0.0], P0)
    oracle = SmpcLaw(oracle_ship(TS), LAM, 0.0, 0.5, 0.0, -0.6, 0.6)
    g = TS**2 * K / T
    rng = np.random.default_rng(7)
    x1 = x2 = 0.0
    u_prev = None
    for _ in range(800):
        y = x1 + GYRO * rng.normal()
        u = law.step(y, reference=0.1)
        if u_prev is not None:
            ref.predict(u_prev)
        ref.update(y)
        est = law.estimate
        scale = np.abs(ref.x).max()
        np.testing.assert_allclose(est["state"], ref.x[:2], rtol=1e-11, atol=1e-11 * scale)
        assert abs(est["disturbance"] - ref.x[2]) <= 1e-11 * scale
        np.testing.assert_allclose(est["covariance"], ref.P, rtol=1e-11, atol=1e-11 * np.abs(ref.P).max())
        # The law at the core's own estimate, with w^ = d_gain d^ = -g d^ (the ship's d is a rudder offset).
        u_ref, _, _ = oracle.step(list(est["state"]), [], [0.1, 0.1, 0.1], w=-g * est["disturbance"])
        assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-12)
        x1, x2 = x2, (TS / T - 1) * x1 + (2 - TS / T) * x2 - ALPHA / (T * TS) * (x2 - x1) ** 3 + g * (u - 0.03)
        u_prev = u
    assert law.k == 800


CONTROLLERS = {
    "paper": paper_law(),
    "rate": paper_law(du_max=np.radians(2.32) * TS),
    "horizon": sr.SMPC(lam=LAM, u_min=-0.6, u_max=0.6, du_max=np.radians(2.32) * TS, horizon=10),
    "offset-free": paper_law(integral_gain=0.3),
}


@pytest.mark.parametrize("name", CONTROLLERS)
def test_simulate_is_the_step_api_fed_its_outputs(name):
    ctrl = CONTROLLERS[name]
    res = sr.simulate(SHIP, ctrl, 600, reference=0.1, disturbance=0.03, estimator=ship_ekf())
    law = ctrl.bind(SHIP, estimator=ship_ekf())
    u = np.array([law.step(y, reference=0.1) for y in res.y])
    assert not res.diverged
    np.testing.assert_array_equal(u, res.u)


def ship_ode():
    return StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "-(r + alpha*r^3)/T + K*(u - d)/T"),
        ts=TS,
        params={"T": T, "K": K, "alpha": ALPHA},
    )


def test_a_state_space_plant_measured_in_heading_and_yaw_rate():
    ode = ship_ode()
    ekf = EKF(ode, np.diag([1e-10, 1e-10, 1e-8]), np.diag([GYRO**2, 1e-8]), x0=[0.0, 0.0], measured=["r"])
    ctrl = paper_law()
    res = sr.simulate(ode, ctrl, 600, reference=0.1, disturbance=0.03, estimator=ekf, x0=[0.0, 0.0])
    law = ctrl.bind(ode, estimator=ekf)
    # The noise-free sensor reads the heading and the yaw rate of the recorded state.
    u = np.array([law.step([res.eta[k, 0], res.eta[k, 1]], reference=0.1) for k in range(600)])
    np.testing.assert_array_equal(u, res.u)
    assert law.estimate["state"].shape == (2,)


def test_monte_carlo_run_zero_is_simulate_with_the_same_seed():
    ctrl, kw = paper_law(), dict(reference=0.1, disturbance=0.03, measurement_noise=GYRO)
    res = sr.simulate(SHIP, ctrl, 800, estimator=ship_ekf(), seed=5, **kw)
    mc = sr.monte_carlo(SHIP, ctrl, 800, 3, estimator=ship_ekf(), seed=5, record=[0, 1], transient=0, **kw)
    np.testing.assert_array_equal(mc.trajectories[0].u, res.u)
    np.testing.assert_array_equal(mc.trajectories[0].y, res.y)
    # Each run has its own noise: run 1's inputs differ from run 0's.
    assert not np.array_equal(mc.trajectories[1].u, res.u)
    # The noise is the sensor's: the heading error stays of the noise's order, not the raw noise's.
    assert 0.0 < mc.metrics["estimation_rms_y"].max() < GYRO


def test_the_estimation_metrics_are_the_replayed_errors():
    steps, transient, d = 1000, 400, 0.03
    ctrl = paper_law()
    mc = sr.monte_carlo(
        SHIP, ctrl, steps, 1, reference=0.1, disturbance=d, estimator=ship_ekf(), record=[0], transient=transient
    )
    tr = mc.trajectories[0]
    law = ctrl.bind(SHIP, estimator=ship_ekf())
    y_hat, d_hat = [], []
    for y in tr.y:
        law.step(y, reference=0.1)
        y_hat.append(law.estimate["state"][0])
        d_hat.append(law.estimate["disturbance"])
    # The recorded estimates are the step API's, and res.metrics() computes the engine's numbers from them.
    np.testing.assert_array_equal(tr.y_hat, y_hat)
    np.testing.assert_array_equal(tr.d_hat, d_hat)
    res = sr.simulate(SHIP, ctrl, steps, reference=0.1, disturbance=d, estimator=ship_ekf())
    for name in ("estimation_rms_y", "estimation_rms_d", "rms_error"):
        assert res.metrics(transient=transient)[name] == mc.metrics[name][0]
    ey = tr.y[transient:] - np.array(y_hat)[transient:]
    ed = d - np.array(d_hat)[transient:]
    assert mc.metrics["estimation_rms_y"][0] == pytest.approx(np.sqrt(np.mean(ey**2)), rel=1e-12)
    assert mc.metrics["estimation_rms_d"][0] == pytest.approx(np.sqrt(np.mean(ed**2)), rel=1e-12)
    # Without an estimator, or without its disturbance state, the metrics say so (NaN).
    plain = sr.monte_carlo(SHIP, ctrl, 200, 1, reference=0.1)
    assert np.isnan(plain.metrics["estimation_rms_y"][0]) and np.isnan(plain.metrics["estimation_rms_d"][0])
    assert np.isnan(sr.simulate(SHIP, ctrl, 200, reference=0.1).metrics()["estimation_rms_y"])
    no_d = EKF(SHIP, Q[:2, :2], GYRO**2, disturbance=False)
    only_y = sr.monte_carlo(SHIP, ctrl, 200, 1, reference=0.1, estimator=no_d)
    assert np.isfinite(only_y.metrics["estimation_rms_y"][0]) and np.isnan(only_y.metrics["estimation_rms_d"][0])


def test_a_batch_of_lanes_is_its_single_laws():
    ctrl, lanes = paper_law(), 11  # a group of 8 and 3 single lanes
    batch = ctrl.bind(SHIP, batch=lanes, estimator=ship_ekf())
    singles = [ctrl.bind(SHIP, estimator=ship_ekf()) for _ in range(lanes)]
    rng = np.random.default_rng(1)
    y = rng.normal(0.0, 0.01, lanes)
    for _ in range(50):
        u = batch.step(y, reference=0.1)
        want = [law.step(float(v), reference=0.1) for law, v in zip(singles, y)]
        np.testing.assert_array_equal(u, want)
        y = y + 0.001 * rng.normal(size=lanes)
    est = batch.estimate
    assert est["state"].shape == (lanes, 2) and est["covariance"].shape == (lanes, 3, 3)
    np.testing.assert_array_equal(est["state"][4], singles[4].estimate["state"])
    np.testing.assert_array_equal(est["disturbance"], [s.estimate["disturbance"] for s in singles])


@pytest.mark.parametrize("model_K", [K, 0.7 * K])
def test_a_constant_load_leaves_no_steady_error_on_the_ship(model_K):
    # The disturbance state integrates the innovation: at rest y^ = y, and the law holds y^ at
    # the reference, with the filter's and the law's model 30 % off in K too.
    model = SHIP.with_params(K=model_K)
    ekf = EKF(model, np.diag([0.0, 1e-10, 1e-4]), 1e-6)
    res = sr.simulate(SHIP, paper_law(), 8000, reference=0.1, disturbance=0.05, estimator=ekf, model=model)
    assert np.abs(res.y[-2000:] - 0.1).max() < 1e-9
    # Without the estimator the paper's law keeps an offset (issue #22's measurement).
    plain = sr.simulate(SHIP, paper_law(), 8000, reference=0.1, disturbance=0.05)
    assert abs(plain.y[-1] - 0.1) > 1e-5


@pytest.mark.parametrize("b", [2.0, 1.4])
def test_a_constant_load_leaves_no_steady_error_at_relative_degree_one(b):
    speed = StateSpace(("v",), "v", rhs=("-c*v^2 + b*(u + d)",), ts=0.5, params={"c": 0.1, "b": 2.0})
    model = speed.with_params(b=b)
    ekf = EKF(model, [1e-8, 1e-6], 1e-6)
    ctrl = sr.SMPC(lam=[], gamma=0.0, sigma=0.5)
    res = sr.simulate(speed, ctrl, 400, reference=1.0, disturbance=-0.3, estimator=ekf, model=model, x0=[0.0])
    assert np.abs(res.y[-100:] - 1.0).max() < 1e-9
    plain = sr.simulate(speed, ctrl, 400, reference=1.0, disturbance=-0.3, model=model, x0=[0.0])
    assert abs(plain.y[-1] - 1.0) > 0.05


def test_a_failed_step_leaves_filters_and_law_unchanged():
    ctrl = paper_law()
    law, twin = ctrl.bind(SHIP, estimator=ship_ekf()), ctrl.bind(SHIP, estimator=ship_ekf())
    for y in (0.0, 0.001):
        assert law.step(y, reference=0.1) == twin.step(y, reference=0.1)
    before = law.estimate
    with pytest.raises(SmpcError, match="y"):
        law.step(float("nan"), reference=0.1)
    with pytest.raises(SmpcError, match="reference"):
        law.step(0.002, reference=float("inf"))
    np.testing.assert_array_equal(law.estimate["covariance"], before["covariance"])
    assert law.k == 2
    assert law.step(0.002, reference=0.1) == twin.step(0.002, reference=0.1)
    law.reset()
    fresh = ctrl.bind(SHIP, estimator=ship_ekf())
    assert law.step(0.01, reference=0.1) == fresh.step(0.01, reference=0.1)


@pytest.mark.parametrize("lanes", [None, 3])
def test_a_prediction_the_laws_own_input_breaks_is_said_to_be_the_laws(lanes):
    # A reference of 1e100 drives the unbounded law's input to ~1e305 in two steps; the
    # filter's prediction with it overflows. The input is the law's, not the caller's: the
    # error names u(k-1), says whose it is (and which lane), and the law is unchanged.
    ctrl = sr.SMPC(lam=LAM, gamma=0.0, sigma=0.5)
    law = ctrl.bind(SHIP, batch=lanes, estimator=ship_ekf()) if lanes else ctrl.bind(SHIP, estimator=ship_ekf())
    y = np.zeros(lanes) if lanes else 0.0
    huge = np.array([[0.0], [0.0], [1e100]]) if lanes else 1e100
    for _ in range(2):
        law.step(y, reference=huge)
    before = law.estimate
    with pytest.raises(sr.ParameterError) as e:
        law.step(y, reference=huge)
    assert e.value.name == "u(k-1)"
    lane = 2 if lanes else 0
    assert f"u(k-1) is the law's own previous input (lane {lane})" in str(e.value)
    assert e.value.value == pytest.approx(law.last["u"][lane] if lanes else law.last["u"], rel=0)
    after = law.estimate
    for key in before:
        np.testing.assert_array_equal(after[key], before[key])
    assert law.k == 2
    # The filter on its own, stepped by the caller: the input is the caller's, named u.
    ekf = ship_ekf()
    ekf.step(0.0)
    with pytest.raises(sr.ParameterError) as e:
        for _ in range(3):
            ekf.step(0.0, 1e305)
    assert e.value.name == "u" and "law" not in str(e.value)


def test_bad_inputs_name_the_argument():
    ctrl = paper_law()
    with pytest.raises(ArgumentTypeError, match="estimator"):
        ctrl.bind(SHIP, estimator="an ekf")
    with pytest.raises(MismatchError, match="estimator's model"):
        ctrl.bind(InternalBenchmark(), estimator=ship_ekf())
    law = ctrl.bind(SHIP, estimator=ship_ekf())
    with pytest.raises(SmpcError, match="y"):
        law.step([0.1, 0.2], reference=0.1)
    with pytest.raises(MismatchError, match="eta is estimated"):
        law.step(0.1, eta=[0.0], reference=0.1)
    with pytest.raises(MismatchError, match="checkpoints of a law bound with an estimator"):
        _ = law.state
    batch = ctrl.bind(SHIP, batch=3, estimator=ship_ekf())
    with pytest.raises(SmpcError, match=r"y must be an array of shape \(3, 1\) or \(3,\)"):
        batch.step(np.zeros((3, 2)), reference=0.1)
    with pytest.raises(ArgumentTypeError, match="estimator"):
        sr.simulate(SHIP, ctrl, 10, estimator=object())
    with pytest.raises(MismatchError, match="estimator: its model"):
        sr.monte_carlo(SHIP, ctrl, 10, 2, estimator=EKF(ship_ode(), 1e-8, 1e-6))
    assert law.estimator is not None and ctrl.bind(SHIP).estimate is None


def test_sweeps_local_and_on_a_process_pool_run_the_estimator():
    from concurrent.futures import ProcessPoolExecutor

    from smpc_rs.distributed import sweep_distributed

    kw = dict(reference=0.1, disturbance=0.03, estimator=ship_ekf(), measurement_noise=GYRO, seed=2)
    grid = {"gamma": [-0.9, -0.95]}
    sw = sr.sweep(SHIP, paper_law(), grid, runs=3, steps=300, **kw)
    for point, res in zip(sw.points, sw.results):
        alone = sr.monte_carlo(SHIP, sr.SMPC(**{**paper_law().params, **point}), 300, 3, **kw)
        np.testing.assert_array_equal(res.metrics["estimation_rms_y"], alone.metrics["estimation_rms_y"])
    # The filter travels to the workers pickled (as its prior): the same numbers.
    with ProcessPoolExecutor(2) as pool:
        far = sweep_distributed(pool, SHIP, paper_law(), grid, runs=3, steps=300, chunk_runs=2, **kw)
    for a, b in zip(sw.results, far.results):
        np.testing.assert_array_equal(a.metrics["rms_error"], b.metrics["rms_error"])
        np.testing.assert_array_equal(a.metrics["estimation_rms_d"], b.metrics["estimation_rms_d"])
