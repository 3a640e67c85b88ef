"""The horizon law ``SMPC(..., horizon=N)`` with a ``StateSpace`` model (docs/theory.md,
Section 11.5): the model's state is rolled forward by its own sampled map, so the plan
sees how the input moves the internal state.

Checked against independent computations: the ship's ODE under Euler plans as
``ShipCourse`` (its normal form is (26)) in every entry point; on plants whose second
state the input moves (RK4 and discrete), the plan is the minimum of the cost (12')
computed by the plain-Python oracle with the model rolled forward by a NumPy RK4 (or the
update map) and minimised by SciPy; the step API is ``simulate`` to the bit.
"""

import functools
import math

import numpy as np
import pytest
from oracle import OraclePlant, horizon_cost
from scipy.optimize import minimize

import smpc_rs as sr
from smpc_rs.models import StateSpace

TS = 1.0
RUDDER, RATE = math.radians(35.0), math.radians(2.32)  # rudder stops and rate per 1 s sample
S2 = dict(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-RUDDER, u_max=RUDDER, du_max=RATE)
LAWS = {
    "paper": {},
    "offset_free": dict(integral_gain=0.3),
    "weights": dict(weight=1e-4, rate_weight=1e-3),
}


def ship_ode(**params) -> StateSpace:
    """The paper's (25) as its user writes it, one Euler step per sample."""
    return StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
        ts=TS,
        params={"K": 0.063, "T": 114.64, "alpha": 30.0, **params},
        method="euler",
    )


def interior(u):
    """Inputs strictly inside the box and the rate limit (the plan is not pinned there)."""
    du = np.diff(u)
    return int(np.sum((np.abs(du) < 0.999 * RATE) & (np.abs(u[1:]) < 0.999 * RUDDER)))


@pytest.mark.parametrize("law", LAWS)
def test_the_ship_ode_plans_as_shipcourse_in_simulate_and_the_step_api(law):
    ode, paper = ship_ode(), sr.models.ShipCourse(ts=TS)
    ctrl = sr.SMPC(**S2, horizon=20, **LAWS[law])
    run = dict(reference=0.3, disturbance=0.02)
    res = sr.simulate(ode, ctrl, 300, x0=[0.0, 0.0], **run)
    same = sr.simulate(paper, ctrl, 300, x0=[0.0, 0.0], **run)
    np.testing.assert_allclose(res.u, same.u, rtol=0, atol=1e-9)
    assert interior(res.u) >= 100, "the plan is mostly inside the limits: the comparison is not of clipped inputs"
    # The step API: the ODE's law stepped with the physical state, ShipCourse's with xi(x).
    ours, theirs = ctrl.bind(ode), ctrl.bind(paper)
    for k in range(120):
        x = res.state[k]
        u = ours.step(x, reference=0.3)
        assert u == res.u[k], "the step API is simulate to the bit"
        assert abs(theirs.step(ode.xi_from_state(x), reference=0.3) - u) <= 1e-9


def test_the_ship_ode_in_monte_carlo_and_sweep_is_shipcourse():
    ode, paper = ship_ode(), sr.models.ShipCourse(ts=TS)
    ctrl = sr.SMPC(**S2, horizon=12)
    mc = dict(
        reference=0.2,
        x0=[0.0, 0.0],
        disturbance=sr.disturbance.Gaussian(0.02, 0.001),
        uncertainty={"K": 0.1, "T": 0.1},
        record=[0, 5],
    )
    ours = sr.monte_carlo(ode, ctrl, 300, 8, **mc)
    assert not ours.metrics["diverged"].any()
    # Each recorded run against ShipCourse at the run's drawn K and T, with its disturbance.
    for run in (0, 5):
        drawn = paper.with_params(K=ours.params["K"][run], T=ours.params["T"][run])
        trajectory = ours.trajectories[run]
        alone = sr.simulate(drawn, ctrl, 300, reference=0.2, x0=[0.0, 0.0], disturbance=trajectory.d, model=paper)
        np.testing.assert_allclose(trajectory.u, alone.u, rtol=0, atol=1e-9)
        assert interior(trajectory.u) >= 50
        assert np.all(np.abs(trajectory.u) <= RUDDER) and np.all(np.abs(np.diff(trajectory.u)) <= RATE * (1 + 1e-12))
    sweep = dict(runs=2, steps=150, reference=0.2, x0=[0.0, 0.0], transient=0)
    sw = sr.sweep(ode, sr.SMPC(**S2), {"horizon": [1, 10]}, **sweep)
    for n, point in zip([1, 10], sw.results):
        alone = sr.monte_carlo(paper, sr.SMPC(**S2, horizon=n), 150, 2, reference=0.2, x0=[0.0, 0.0], transient=0)
        np.testing.assert_allclose(point.metrics["rms_error"], alone.metrics["rms_error"], rtol=1e-8, atol=0)


# ---------------------------------------------------------------------------------------
# Plants whose internal state the input moves: the oracle


def rk4_map(rhs, ts, substeps):
    """``x(k+1)`` by ``substeps`` classic Runge-Kutta steps of ``dx/dt = rhs(x, u)``."""

    def step(x, u):
        x, h = np.asarray(x, float), ts / substeps
        for _ in range(substeps):
            k1 = rhs(x, u)
            k2 = rhs(x + 0.5 * h * k1, u)
            k3 = rhs(x + 0.5 * h * k2, u)
            k4 = rhs(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return list(x)

    return step


def u_moved(kind):
    """``(StateSpace, oracle)``: relative degree 1, ``y = a``, and a second state ``b`` that
    ``u`` moves; the oracle's ``f``, ``g`` derived by hand (forward difference of ``a`` for
    the continuous model, the update's ``a`` row for the discrete one)."""
    if kind == "rk4":
        ts, c = 0.1, 0.5
        model = StateSpace(("a", "b"), "a", rhs=("-a + b + u", "-2*b + c*sin(a) + u"), ts=ts, params={"c": c})
        rhs = lambda x, u: np.array([-x[0] + x[1] + u, -2 * x[1] + c * math.sin(x[0]) + u])  # noqa: E731
        advance = rk4_map(rhs, ts, 4)
        f = lambda xi, x: x[0] + ts * (-x[0] + x[1])  # noqa: E731
        g = lambda xi, x: ts  # noqa: E731
    else:
        c = 0.2
        update = ("0.8*a + 0.3*b + 0.5*u", "c*sin(a) + 0.7*b + 0.4*tanh(u)")
        model = StateSpace(("a", "b"), "a", update=update, ts=1.0, params={"c": c})
        advance = lambda x, u: [0.8 * x[0] + 0.3 * x[1] + 0.5 * u, c * math.sin(x[0]) + 0.7 * x[1] + 0.4 * math.tanh(u)]  # noqa: E731
        f = lambda xi, x: 0.8 * x[0] + 0.3 * x[1]  # noqa: E731
        g = lambda xi, x: 0.5  # noqa: E731
    oracle = OraclePlant(1, 2, f, g, None, 0.0)
    oracle.advance = advance
    return model, oracle


BOX, STEP = 0.6, 0.15


def law_plan(ctrl, model, x, yd):
    """The plan of the first step from the state ``x``: ``u(0)`` and the shifted rest."""
    law = ctrl.bind(model)
    u = law.step(x, reference=yd)
    plan = law.state["memory"][0][-ctrl.horizon :]
    return np.r_[u, plan[:-1]]


def scipy_plan(cost, n, u_prev):
    """The minimum of ``cost`` under the box and the rate limits, by SLSQP from rest."""

    def step(v, j):
        return v[j] - (v[j - 1] if j else u_prev)

    rate = [{"type": "ineq", "fun": lambda v, j=j, s=s: STEP - s * step(v, j)} for j in range(n) for s in (1, -1)]
    best = minimize(
        cost, np.full(n, u_prev), method="SLSQP", bounds=[(-BOX, BOX)] * n, constraints=rate,
        options={"ftol": 1e-16, "maxiter": 500},
    )  # fmt: skip
    return best.x


@pytest.mark.parametrize("kind", ["rk4", "discrete"])
def test_the_plan_is_the_minimum_of_the_cost_with_the_model_rolled_forward(kind):
    model, oracle = u_moved(kind)
    rng = np.random.default_rng(11)
    n, active, checked = 6, 0, 0
    for trial in range(6):
        x = list(rng.normal(0, 0.4, 2))
        yd = [float(rng.normal(0, 0.3))] * 2
        u_prev = float(rng.uniform(-0.3, 0.3))
        weight, rate_weight = (0.0, 0.0) if trial % 2 == 0 else (2e-4, 5e-4)
        ctrl = sr.SMPC(
            lam=[], gamma=0.3, sigma=0.4, weight=weight, rate_weight=rate_weight, u_min=-BOX, u_max=BOX,
            du_max=STEP, u_prev0=u_prev, horizon=n,
        )  # fmt: skip
        v = law_plan(ctrl, model, x, yd)
        cost = functools.partial(horizon_cost, oracle, [], 0.3, 0.4, weight, rate_weight, x, x, yd, 0.0, u_prev)
        w = scipy_plan(cost, n, u_prev)
        base, best = cost(v), cost(w)
        scale = max(best, 1e-12)
        assert base <= best + 1e-9 * scale, (kind, trial, base, best)
        np.testing.assert_allclose(v, w, rtol=0, atol=1e-5)
        steps = np.diff(np.r_[u_prev, v])
        assert np.all(np.abs(v) <= BOX + 1e-15) and np.all(np.abs(steps) <= STEP * (1 + 1e-12))
        active += int(np.any(np.abs(v) >= BOX - 1e-9) or np.any(np.abs(steps) >= STEP * (1 - 1e-9)))
        checked += int(np.any(np.abs(v) < BOX - 1e-3))
    assert active >= 2 and checked >= 2, "limits and free inputs both met: the test is not vacuous"


@pytest.mark.parametrize("kind", ["rk4", "discrete"])
def test_the_plan_sees_the_input_move_the_internal_state(kind):
    """The same cost with the state held where ``p`` would leave it (the input's effect on
    ``b`` ignored) has another minimum: the law's plan is the one of the true rollout."""
    model, oracle = u_moved(kind)
    x, yd, u_prev, n = [0.3, -0.2], [0.25, 0.25], 0.1, 6
    ctrl = sr.SMPC(
        lam=[], gamma=0.3, sigma=0.4, weight=2e-4, u_min=-BOX, u_max=BOX, du_max=STEP, u_prev0=u_prev, horizon=n
    )
    v = law_plan(ctrl, model, x, yd)
    blind = OraclePlant(1, 2, oracle.f, oracle.g, None, 0.0)
    blind.advance = lambda x, u: oracle.advance(x, 0.0)
    for rollout, close in ((oracle, True), (blind, False)):
        cost = functools.partial(horizon_cost, rollout, [], 0.3, 0.4, 2e-4, 0.0, x, x, yd, 0.0, u_prev)
        w = scipy_plan(cost, n, u_prev)
        assert (np.max(np.abs(v - w)) <= 1e-5) == close, (rollout is oracle, v, w)


@pytest.mark.parametrize("kind", ["rk4", "discrete"])
def test_the_step_api_is_simulate_to_the_bit(kind):
    model, _ = u_moved(kind)
    ctrl = sr.SMPC(lam=[], gamma=0.3, sigma=0.4, integral_gain=0.2, u_min=-BOX, u_max=BOX, du_max=STEP, horizon=8)
    res = sr.simulate(model, ctrl, 80, reference=0.4, x0=[0.1, -0.3])
    assert np.all(np.isfinite(res.u)) and abs(res.y[-1] - 0.4) < 1e-3
    law = ctrl.bind(model)
    got = [law.step(res.state[k], reference=0.4) for k in range(80)]
    np.testing.assert_array_equal(got, res.u)
    batch = ctrl.bind(model, batch=3)
    for k in range(30):
        u = batch.step(np.repeat(res.state[k][None], 3, axis=0), reference=[[0.4] * 2])
        np.testing.assert_array_equal(u, [res.u[k]] * 3)


def test_errors_with_a_state_space_model_stay_clear():
    ode = ship_ode()
    ctrl = sr.SMPC(**S2, horizon=5)
    # Refused until the rollout advanced the model by its own map; now it runs.
    res = sr.simulate(ode, ctrl, 20, reference=0.1)
    assert np.all(np.isfinite(res.u)) and np.all(np.abs(res.u) <= RUDDER)
    law = ctrl.bind(ode)
    with pytest.raises(sr.ParameterError, match=r"x has length 3, but the law has 1 lane\(s\) of 2 states"):
        law.step([0.0, 0.0, 0.0], reference=0.1)
    with pytest.raises(sr.MismatchError, match="eta is for normal-form models"):
        law.step([0.0, 0.0], [0.0, 0.0], reference=0.1)
    with pytest.raises(sr.MismatchError, match="model must have the plant's shape"):
        sr.simulate(ode, ctrl, 10, model=sr.models.ShipCourse(ts=TS))
