"""The EKF (docs/theory.md, section 15) against independent computations: its exact
Jacobians against SymPy's derivatives of the plants' equations (and of a StateSpace
plant's RK4 map) and central differences, the Kalman filter's steady-state gain from
scipy's discrete Riccati solver on linear plants, a plain NumPy EKF on the ship step by
step, the disturbance state against a constant rudder offset, and every bad input."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from oracle import NumpyShipEKF
from scipy.linalg import solve_discrete_are

import smpc_rs as sr
from smpc_rs.estimation import EKF
from smpc_rs.models import Expression, InternalBenchmark, Manipulator, PythonPlant, ShipCourse, StateSpace

SHIP = dict(T=114.64, K=0.063, alpha=30.0)


def jacobian_at(exprs, symbols, point):
    """SymPy's Jacobian of ``exprs`` in ``symbols``, at ``point`` (a dict), as floats."""
    jac = sp.Matrix(exprs).jacobian(sp.Matrix(symbols))
    return np.array(jac.subs(point).evalf(30), dtype=float)


X1, X2, E1, E2, D, U = sp.symbols("x1 x2 eta1 eta2 d u", real=True)


def ship_map(ts, T, K, alpha):
    """(26): (x2, (ts/T - 1) x1 + (2 - ts/T) x2 - alpha/(T ts) (x2 - x1)^3 + ts^2 K/T (u - d), d)."""
    a = sp.Rational(1) * ts / T
    f = (a - 1) * X1 + (2 - a) * X2 - alpha / (T * ts) * (X2 - X1) ** 3
    return [X2, f + ts**2 * K / T * (U - D), D]


def test_the_ships_jacobian_is_sympys_derivative_of_26():
    ship = ShipCourse()
    ekf = EKF(ship, 1e-6, 1e-6)
    point = {X1: 0.2, X2: 0.23, D: 0.05, U: -0.1}
    nxt, a = ekf.transition([0.2, 0.23], u=-0.1, d=0.05)
    exprs = ship_map(sp.Float(0.1), sp.Float(114.64), sp.Float(0.063), sp.Float(30.0))
    np.testing.assert_allclose(a, jacobian_at(exprs, [X1, X2, D], point), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(nxt, [float(e.subs(point)) for e in exprs], rtol=1e-14)
    y, h = ekf.measurement([0.2, 0.23])
    assert y.tolist() == [0.2] and h.tolist() == [[1.0, 0.0, 0.0]]


def test_the_manipulators_and_internal_benchmarks_jacobians_are_sympys():
    ts, m, l, b, grav = 0.01, 1.2, 0.8, 0.5, 9.81
    arm = Manipulator(ts=ts, m=m, l=l, b=b, grav=grav)
    J = m * l**2
    f = 2 * X2 - X1 - (b * ts / J) * (X2 - X1) - (ts**2 * m * grav * l / J) * sp.sin(X1) + ts**2 / J * (U + D)
    point = {X1: 0.7, X2: 0.71, D: 0.3, U: 2.0}
    _, a = EKF(arm, 1e-6, 1e-6).transition([0.7, 0.71], u=2.0, d=0.3)
    np.testing.assert_allclose(a, jacobian_at([X2, f, D], [X1, X2, D], point), rtol=1e-14, atol=1e-16)

    p = dict(a1=0.5, a2=0.2, a3=0.3, b0=1.0, b1=0.5, c1=0.5, c2=0.2, c3=0.4, c4=0.1)
    bench = InternalBenchmark(**p)
    f = p["a1"] * sp.sin(X1) + p["a2"] * X2 + p["a3"] * sp.tanh(E1)
    g = p["b0"] + p["b1"] / (1 + X1**2)
    exprs = [
        X2,
        f + g * U + D,
        p["c1"] * E1 + p["c2"] * sp.sin(X2),
        p["c3"] * E2 + p["c4"] * E1 * X1 / (1 + X1**2),
        D,
    ]
    state = [0.3, -0.4, 0.5, 0.2]
    point = dict(zip([X1, X2, E1, E2, D, U], [*state, 0.1, 0.7]))
    nxt, a = EKF(bench, 1e-6, 1e-6).transition(state, u=0.7, d=0.1)
    np.testing.assert_allclose(a, jacobian_at(exprs, [X1, X2, E1, E2, D], point), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(nxt, [float(e.subs(point)) for e in exprs], rtol=1e-14)


def ship_ode(**kw) -> StateSpace:
    return StateSpace(
        ("psi", "r"),
        kw.pop("output", "psi"),
        rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
        ts=0.1,
        params=SHIP,
        **kw,
    )


def test_a_state_space_plants_rk4_map_differentiates_exactly():
    substeps, ts = 2, 0.1
    plant = ship_ode(method="rk4", substeps=substeps, output="atan(psi)")
    psi, r = sp.symbols("psi r", real=True)

    def F(x):
        return sp.Matrix([x[1], (SHIP["K"] * (U - D) - x[1] - SHIP["alpha"] * x[1] ** 3) / SHIP["T"]])

    # The RK4 map written out symbolically, then differentiated by SymPy.
    x = sp.Matrix([psi, r])
    h = sp.Rational(1, substeps) * ts
    for _ in range(substeps):
        k1 = F(x)
        k2 = F(x + h / 2 * k1)
        k3 = F(x + h / 2 * k2)
        k4 = F(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    state, d, u = [0.1, 0.02], 0.05, 0.3
    point = {psi: state[0], r: state[1], D: d, U: u}
    want = jacobian_at([*x, D], [psi, r, D], point)
    ekf = EKF(plant, 1e-6, 1e-6)
    nxt, a = ekf.transition(state, u=u, d=d)
    np.testing.assert_allclose(a, want, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(nxt[:2], [float(v.subs(point)) for v in x], rtol=1e-14)
    # A central difference of the engine's own sample agrees to its truncation error.
    step = 1e-6
    fd = np.empty((2, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        up = ekf.transition(np.add(state, e[:2]), u=u, d=d + e[2])[0][:2]
        down = ekf.transition(np.subtract(state, e[:2]), u=u, d=d - e[2])[0][:2]
        fd[:, j] = (up - down) / (2 * step)
    np.testing.assert_allclose(a[:2], fd, rtol=1e-6, atol=1e-9)
    # The output atan(psi): H = (1 / (1 + psi^2), 0, 0).
    y, hm = ekf.measurement(state)
    np.testing.assert_allclose(y, [np.arctan(0.1)], rtol=1e-15)
    np.testing.assert_allclose(hm, [[1 / (1 + 0.01), 0.0, 0.0]], rtol=1e-15)


def steady_gain(A, H, Q, R):
    """The Kalman filter's steady-state gain from the prior covariance of the DARE."""
    P = solve_discrete_are(A.T, H.T, Q, R)
    return P @ H.T @ np.linalg.inv(H @ P @ H.T + R)


def run(ekf, steps, rng, outputs=1):
    for k in range(steps):
        y = rng.normal(size=outputs) if outputs > 1 else float(rng.normal())
        ekf.step(y, None if k == 0 else float(rng.normal()))


def test_on_a_linear_plant_the_gain_converges_to_the_riccati_gain():
    a1, a2, b = -0.5, 1.2, 0.3
    plant = Expression(2, 0, f="a1*x1 + a2*x2", g="b", dgain="1", params=dict(a1=a1, a2=a2, b=b))
    Q = np.diag([1e-4, 2e-3, 1e-5])
    Q[0, 1] = Q[1, 0] = 1e-4
    R = np.array([[0.01]])
    ekf = EKF(plant, Q, 0.01)
    run(ekf, 400, np.random.default_rng(1))
    A = np.array([[0.0, 1.0, 0.0], [a1, a2, 1.0], [0.0, 0.0, 1.0]])
    H = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(ekf.transition([0.3, 0.1], u=0.5, d=0.2)[1], A)
    np.testing.assert_allclose(ekf.gain, steady_gain(A, H, Q, R), rtol=1e-10)
    # The covariance after an update: (I - K H) P_prior with P_prior the Riccati solution.
    P = solve_discrete_are(A.T, H.T, Q, R)
    np.testing.assert_allclose(ekf.covariance, (np.eye(3) - ekf.gain @ H) @ P, rtol=1e-9, atol=1e-15)


def test_a_linear_state_space_plant_with_a_measured_state_gets_the_riccati_gain():
    # A discrete mass-spring-damper, position and velocity measured (by name).
    plant = StateSpace(
        ("x", "v"),
        "x",
        update=("x + 0.1*v", "v + 0.1*(-k*x - c*v + u + d)"),
        ts=0.1,
        params=dict(k=2.0, c=0.4),
    )
    Q = np.diag([1e-5, 1e-4, 1e-6])
    R = np.diag([1e-3, 4e-3])
    ekf = EKF(plant, [1e-5, 1e-4, 1e-6], [1e-3, 4e-3], measured=["v"])
    assert ekf.measured == [1]
    run(ekf, 2000, np.random.default_rng(2), outputs=2)  # the slow disturbance mode: 500 steps leave 5e-4
    A = np.array([[1.0, 0.1, 0.0], [-0.2, 1 - 0.04, 0.1], [0.0, 0.0, 1.0]])
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(ekf.transition([0.0, 0.0], u=0.0)[1], A, rtol=1e-15)
    np.testing.assert_allclose(ekf.gain, steady_gain(A, H, Q, R), rtol=1e-9)


def true_ship(steps, d, rng, noise):
    """Headings of (26) under a rudder sweep and a constant rudder offset ``d``, with
    white measurement noise, and the inputs (NumPy, independent of the core)."""
    ts, T, K, alpha = 0.1, 114.64, 0.063, 30.0
    a, c, g = ts / T, alpha / (T * ts), ts**2 * K / T
    x1 = x2 = 0.0
    ys, us = [], []
    for k in range(steps):
        u = 0.1 * np.sin(2 * np.pi * k * ts / 60.0)
        ys.append(x1 + noise * rng.normal())
        us.append(u)
        x1, x2 = x2, (a - 1) * x1 + (2 - a) * x2 - c * (x2 - x1) ** 3 + g * (u - d)
    return np.array(ys), np.array(us)


def test_on_the_ship_it_is_a_numpy_ekf_step_by_step():
    Q = np.diag([1e-10, 1e-8, 1e-8])
    R = np.array([[(0.05 * np.pi / 180) ** 2]])
    x0, P0 = [0.01, 0.0], np.diag([1e-4, 1e-4, 0.01])
    ekf = EKF(ShipCourse(), Q, R, x0=x0, p0=P0)
    ref = NumpyShipEKF(0.1, 114.64, 0.063, 30.0, Q, R, [*x0, 0.0], P0)
    ys, us = true_ship(600, 0.03, np.random.default_rng(3), 0.05 * np.pi / 180)
    for k, y in enumerate(ys):
        if k:
            ref.predict(us[k - 1])
        ref.update(y)
        ekf.step(y, None if k == 0 else us[k - 1])
        np.testing.assert_allclose(ekf.state, ref.x[:2], rtol=1e-12, atol=1e-12 * np.abs(ref.x).max())
        assert abs(ekf.disturbance - ref.x[2]) <= 1e-12 * max(abs(ref.x[2]), np.abs(ref.x).max())
        np.testing.assert_allclose(ekf.covariance, ref.P, rtol=1e-12, atol=1e-12 * np.abs(ref.P).max())


def test_the_disturbance_state_converges_to_a_constant_rudder_offset():
    offset, noise = 0.05, 0.05 * np.pi / 180
    ys, us = true_ship(6000, offset, np.random.default_rng(4), noise)
    # No noise on the exact shift x1(k+1) = x2(k): a semi-definite Q.
    ekf = EKF(ShipCourse(), [0.0, 1e-12, 1e-12], noise**2)
    for k, y in enumerate(ys):
        ekf.step(y, None if k == 0 else us[k - 1])
    assert abs(ekf.disturbance - offset) < 1e-3
    # The error is within 3 of the standard deviations the filter believes, which are small.
    assert abs(ekf.disturbance - offset) < 3 * np.sqrt(ekf.covariance[2, 2]) < 1.5e-2


def test_reset_returns_to_the_prior_and_the_first_step_takes_no_input():
    ekf = EKF(ShipCourse(), 1e-8, 1e-6, x0=[0.1, 0.1], d0=0.02)
    first = ekf.step(0.2)
    ekf.step(0.21, 0.0)
    ekf.reset()
    np.testing.assert_array_equal(ekf.state, [0.1, 0.1])
    assert ekf.disturbance == 0.02
    np.testing.assert_array_equal(ekf.covariance, np.eye(3))
    np.testing.assert_array_equal(ekf.step(0.2), first)
    assert EKF(ShipCourse(), 1e-8, 1e-6, disturbance=False).disturbance is None


def test_a_measured_index_or_d0_of_the_wrong_kind_names_it():
    # Found by test_properties_estimation.py: measured=[2**64] was pyo3's OverflowError, a d0
    # that is not a number a bare TypeError from float().
    with pytest.raises(
        sr.ParameterError, match=r"measured\[0\] must be an integer in \[0, 1\], got 18446744073709551616"
    ):
        EKF(ShipCourse(), 1e-6, [1e-4, 1e-4], measured=[2**64])
    with pytest.raises(sr.ParameterError, match=r"measured\[0\] must be an integer in \[0, 1\], got 2"):
        EKF(ShipCourse(), 1e-6, [1e-4, 1e-4], measured=[2])
    with pytest.raises(sr.ArgumentTypeError, match="d0 must be a real number") as info:
        EKF(ShipCourse(), 1e-6, 1e-4, d0={"a": 1.0})
    assert info.value.name == "d0"


def test_bad_inputs_name_the_argument():
    ship = ShipCourse()

    def error(kind, match, *args, **kw):
        with pytest.raises(kind) as info:
            EKF(*args, **kw)
        assert str(info.value) == match
        return info.value

    err = error(
        sr.ParameterError,
        "process_noise must be a float, a vector of 3 (the diagonal) or a 3 x 3 matrix over the "
        "estimate (x1, x2, d), got an array of shape (2,)",
        ship,
        [1.0, 1.0],
        1.0,
    )
    assert err.name == "process_noise"
    error(
        sr.ParameterError,
        "process_noise must be a symmetric matrix, got entry (1, 0) = 0 but (0, 1) = 0.5",
        ship,
        [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]],
        1.0,
    )
    error(
        sr.ParameterError,
        "process_noise must be positive semi-definite (every eigenvalue >= 0), got a matrix whose "
        "smallest eigenvalue is -1",
        ship,
        -1.0,
        1.0,
    )
    error(
        sr.ParameterError,
        "measurement_noise must be positive definite (every eigenvalue > 0), got a matrix whose "
        "smallest eigenvalue is 0",
        ship,
        1.0,
        0.0,
    )
    error(
        sr.ParameterError,
        "measurement_noise must be a float, a vector of 1 (the diagonal) or a 1 x 1 matrix over the "
        "measurement (y), got an array of shape (2, 2)",
        ship,
        1.0,
        np.eye(2),
    )
    error(sr.ParameterError, "process_noise must be finite, but entry 0 is NaN", ship, np.nan, 1.0)
    error(
        sr.ParameterError,
        "p0 must be positive semi-definite (every eigenvalue >= 0), got a matrix whose smallest eigenvalue is -2",
        ship,
        1.0,
        1.0,
        p0=[1.0, 1.0, -2.0],
    )
    error(sr.ParameterError, "x0 has length 3, but the model's state has 2 entries", ship, 1.0, 1.0, x0=[0, 0, 0])
    error(
        sr.ParameterError,
        "measured must be distinct state indices in 0 .. 1 other than 0 (x1 is the output, always measured), got 0",
        ship,
        1.0,
        1.0,
        measured=[0],
    )
    error(
        sr.ParameterError,
        "measured[0] must be a state name (psi, r), got 'yaw'",
        ship_ode(),
        1.0,
        1.0,
        measured=["yaw"],
    )
    error(
        sr.ArgumentTypeError,
        "measured must be a sequence of state indices (int) or state names, got str",
        ship_ode(),
        1.0,
        1.0,
        measured="r",
    )
    error(sr.ArgumentTypeError, "model must be an smpc_rs.models plant, got str", "ShipCourse", 1.0, 1.0)
    error(
        sr.MismatchError,
        "disturbance=True estimates the matched disturbance d, which does not enter this model "
        "(its disturbance_gain is 0): use disturbance=False",
        Expression(1, 0, f="x1", g="1", dgain="0"),
        1.0,
        1.0,
    )
    error(
        sr.MismatchError,
        "disturbance=True estimates the plant's disturbance d, which this StateSpace model's "
        "equations never read: use disturbance=False",
        StateSpace(("x",), "x", update=("0.5*x + u",), ts=1.0),
        1.0,
        1.0,
    )
    error(
        sr.MismatchError,
        "the EKF differentiates the model's equations exactly, which a PythonPlant's callables do not "
        "expose: write the model as an Expression or a StateSpace plant",
        PythonPlant(2, 0, f=lambda xi, eta, p: xi[1], g=lambda xi, eta, p: 1.0),
        1.0,
        1.0,
    )

    ekf = EKF(ship, 1e-8, 1e-6)
    with pytest.raises(sr.ParameterError, match=r"^u must be None at the first step \(x0 and p0"):
        ekf.step(0.1, 0.0)
    with pytest.raises(sr.ParameterError, match=r"^y must be finite, but entry 0 is NaN$"):
        ekf.step(float("nan"))
    with pytest.raises(sr.ParameterError, match=r"^y has length 2, but the EKF measures 1 value\(s\): the output$"):
        ekf.step([0.1, 0.2])
    ekf.step(0.1)
    state = ekf.state
    with pytest.raises(sr.ParameterError, match=r"^u must be the input applied at the previous step"):
        ekf.step(0.1)
    with pytest.raises(sr.ParameterError, match=r"^u must be a finite number, got inf$"):
        ekf.step(0.1, float("inf"))
    with pytest.raises(sr.ArgumentTypeError, match=r"^u must be a real number, got str$"):
        ekf.step(0.1, "0")
    np.testing.assert_array_equal(ekf.state, state)  # nothing changed
