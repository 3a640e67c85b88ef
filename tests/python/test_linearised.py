"""Models not affine in the input (docs/theory.md 12.6): the one-step laws linearise the
model at their own input until the input settles; the horizon law evaluates it at each
planned input. Checked against closed forms (the kinematic heading's `atan`), SciPy's
minimisers of the nonlinear one-step cost (the fixed point is its stationary point) and
of the horizon law's cost with the model's own functions rolled forward, exact tracking
with an exact discrete model, and the batch, study and step-API paths against `simulate`
bit for bit."""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from oracle import horizon_cost
from scipy.optimize import minimize_scalar
from test_horizon_statespace import BOX, STEP, law_plan, scipy_plan
from test_statespace import ship_ode

import smpc_rs as sr
from smpc_rs.models import StateSpace

V, L, TS = 5.0, 2.5, 0.1


def heading(method: str = "euler") -> StateSpace:
    """A kinematic bicycle's heading, ``psi' = v/L tan(u)`` (``u`` the steering angle): ``r = 1``."""
    return StateSpace(("psi",), "psi", rhs=("v/L*tan(u)",), ts=TS, params={"v": V, "L": L}, method=method)


def phi(psi: float, u: float) -> float:
    """The law's model of ``psi(k+1)``: one Euler step of the heading."""
    return psi + TS * V / L * math.tan(u)


def test_the_linearisation_is_the_tangent_of_the_model():
    p = heading()
    assert p.r == 1 and p.linearised and p.normal_form().linearised_at == "u_lin"
    assert "linearised at the input u_lin" in str(p.normal_form())
    for psi, at in [(0.1, 0.2), (-0.3, -0.7), (0.0, 0.0)]:
        f, g = p.drift_gain([psi], [psi], at=at)
        slope = TS * V / L / math.cos(at) ** 2
        assert g == pytest.approx(slope, rel=1e-14)
        assert f == pytest.approx(phi(psi, at) - slope * at, rel=1e-14, abs=1e-16)
        # f + g u is the model to first order in u - at: the tangent's error is O((u - at)^2).
        for du in (1e-3, 1e-4):
            assert abs(f + g * (at + du) - phi(psi, at + du)) < 2 * abs(g) * du**2 * (1 + 4 * abs(math.tan(at)))
    with pytest.raises(sr.MismatchError, match="not affine in u"):
        p.normal_form().expression()


def test_without_weights_the_law_hits_the_target_of_the_nonlinear_model():
    # gamma = sigma = 0, the model exact (Euler truth): s(k+1) = 0 by tan(u) = ..., in one step.
    res = sr.simulate(heading(), sr.SMPC(lam=[], gamma=0.0, sigma=0.0), 40, reference=0.3, x0=[0.0])
    assert res.u[0] == pytest.approx(math.atan(0.3 * L / (TS * V)), rel=1e-14)
    assert np.all(np.abs(res.s[1:]) < 1e-14)
    assert np.all(np.abs(res.y[1:] - 0.3) < 1e-14)


@pytest.mark.parametrize("weight,gamma", [(0.05, -0.5), (0.5, 0.3)])
def test_the_input_minimises_the_nonlinear_one_step_cost(weight, gamma):
    # The fixed point is a stationary point of (h0 + Phi(u))^2 + lambda u^2 (12.6), with
    # h0 = -y_d(k+1) + gamma s(k) + sigma s_bar(k) for r = 1 (the feedback correction as
    # recorded: the reaching law's target missed by the weighted law).
    ctrl = sr.SMPC(lam=[], gamma=gamma, sigma=0.5, weight=weight)
    ref = 0.4 * np.sin(np.arange(70) / 9.0)
    res = sr.simulate(heading(), ctrl, 60, reference=ref, x0=[0.05])
    for k in range(60):
        psi, s = res.state[k][0], res.s[k]
        h0 = -ref[k + 1] + gamma * s + 0.5 * res.s_bar[k]

        def cost(u, psi=psi, h0=h0):
            return (h0 + phi(psi, u)) ** 2 + weight * u**2

        best = minimize_scalar(cost, bounds=(-1.4, 1.4), method="bounded", options={"xatol": 1e-13})
        assert res.u[k] == pytest.approx(best.x, abs=1e-7), k
        # Stationarity, exactly: g (h0 + Phi(u)) + lambda u = 0 at the applied input.
        u = res.u[k]
        g = TS * V / L / math.cos(u) ** 2
        assert abs(g * (h0 + phi(psi, u)) + weight * u) < 1e-12 * (1 + abs(g))


def test_a_discrete_map_not_affine_in_u_is_tracked_exactly():
    # y(k+2) = x1 + 0.2 x2 + 0.01 sin(u) + 0.005 u^3 + ...: r = 2, exact model, gamma = sigma = 0.
    update = ("x1 + 0.1*x2", "x2 + 0.1*sin(u) + 0.05*u^3 - 0.01*x1")
    p = StateSpace(("x1", "x2"), "x1", update=update, ts=0.1)
    assert p.r == 2 and p.normal_form().linearised_at
    res = sr.simulate(p, sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.0), 60, reference=0.3, x0=[0.0, 0.0])
    assert np.all(np.abs(res.s[1:]) < 1e-13)
    # The applied inputs solve the map's own equation for the surface's target.
    for k in range(1, 20):
        x1, x2 = res.state[k]
        y_next = x1 + 0.1 * x2  # y(k+1): no u
        x2_next = x2 + 0.1 * math.sin(res.u[k]) + 0.05 * res.u[k] ** 3 - 0.01 * x1
        y2 = y_next + 0.1 * x2_next
        # s(k+1) = (y(k+2) - y_d) - 0.5 (y(k+1) - y_d) = 0
        assert (y2 - 0.3) - 0.5 * (y_next - 0.3) == pytest.approx(0.0, abs=1e-13)


def test_limits_and_rate_limits_hold_and_a_disturbance_is_rejected():
    ctrl = sr.SMPC(lam=[], gamma=0.0, sigma=0.5, u_min=-0.5, u_max=0.5, du_max=0.1)
    res = sr.simulate(heading(), ctrl, 200, reference=0.5, x0=[0.0])
    assert np.all(np.abs(res.u) <= 0.5 + 1e-15)
    assert np.all(np.abs(np.diff(res.u)) <= 0.1 + 1e-12) and abs(res.u[0]) <= 0.1 + 1e-12
    assert abs(res.y[-1] - 0.5) < 1e-9


def uncertain_heading_runs(ctrl):
    p = heading("rk4")
    mc = sr.monte_carlo(
        p, ctrl, steps=150, runs=40, reference=0.3, uncertainty={"v": 0.2}, record=range(40), seed=2, model=heading()
    )
    return p, mc


@pytest.mark.parametrize("du_max", [None, 0.05])
def test_a_study_gives_each_run_the_bits_of_its_own_simulate(du_max):
    # 40 runs in lanes of a batch, each lane's iteration its own: equal to simulate, bit for bit.
    ctrl = sr.SMPC(lam=[], gamma=-0.3, sigma=0.5, u_min=-0.6, u_max=0.6, du_max=du_max)
    p, mc = uncertain_heading_runs(ctrl)
    for run in range(40):
        drawn = p.with_params(v=float(mc.params["v"][run]))
        again = sr.simulate(drawn, ctrl, 150, reference=0.3, model=heading())
        np.testing.assert_array_equal(again.u, mc.trajectories[run].u)


def test_the_step_api_equals_simulate():
    ctrl = sr.SMPC(lam=[], gamma=-0.3, sigma=0.5, u_min=-0.6, u_max=0.6)
    p = heading()
    ref = 0.3 * np.cos(np.arange(120) / 15.0)
    res = sr.simulate(p, ctrl, 100, reference=ref, x0=[0.1])
    law = ctrl.bind(p)
    batch = ctrl.bind(p, batch=5)
    for k in range(100):
        assert law.step(res.state[k], reference=ref[k : k + 2]) == res.u[k], k
        np.testing.assert_array_equal(
            batch.step(np.tile(res.state[k], (5, 1)), reference=ref[None, k : k + 2]), res.u[k]
        )


# ---------------------------------------------------------------------------------------
# The horizon law: its rollout evaluates the model at each planned input (12.6)


def discrete_r2() -> tuple[StateSpace, SimpleNamespace]:
    """``a(k+1) = 0.9 a + 0.2 b``, ``b(k+1) = 0.5 a + 0.6 b + 0.3 sin(u) + 0.25 u``, ``y = a``:
    ``r = 2``, ``y(k+2)`` not affine in ``u``; the oracle's chain is the map itself."""
    model = StateSpace(("a", "b"), "a", update=("0.9*a + 0.2*b", "0.5*a + 0.6*b + 0.3*sin(u) + 0.25*u"), ts=1.0)

    def advance(x, v):
        return [0.9 * x[0] + 0.2 * x[1], 0.5 * x[0] + 0.6 * x[1] + 0.3 * math.sin(v) + 0.25 * v]

    oracle = SimpleNamespace(r=2, advance=advance, phi=lambda xi, x, v: advance(advance(x, v), 0.0)[0])
    return model, oracle


def heading_oracle() -> tuple[StateSpace, SimpleNamespace]:
    return heading(), SimpleNamespace(r=1, advance=lambda x, v: [phi(x[0], v)], phi=lambda xi, x, v: phi(x[0], v))


@pytest.mark.parametrize("plant", ["heading", "discrete_r2"])
def test_the_horizon_plan_minimises_the_cost_of_the_nonlinear_model(plant):
    # (12') with the model's own Phi rolled forward (tan, sin: no f + g u anywhere in the
    # oracle), under box and rate limits: SciPy's SLSQP and the law's plan agree.
    model, oracle = heading_oracle() if plant == "heading" else discrete_r2()
    lam = [] if plant == "heading" else [-0.6]
    rng = np.random.default_rng(5)
    n, active, free = 6, 0, 0
    for trial in range(6):
        x = list(rng.normal(0, 0.3, len(model.states)))
        yd = [float(rng.normal(0, 0.6))] * (oracle.r + 1)
        u_prev = float(rng.uniform(-0.3, 0.3))
        weight, rate_weight = (0.0, 0.0) if trial % 2 == 0 else (2e-3, 5e-3)
        ctrl = sr.SMPC(
            lam=lam, gamma=0.3, sigma=0.4, weight=weight, rate_weight=rate_weight, u_min=-BOX, u_max=BOX,
            du_max=STEP, u_prev0=u_prev, horizon=n,
        )  # fmt: skip
        v = law_plan(ctrl, model, x, yd)
        xi = model.xi_from_state(x)
        cost = functools.partial(horizon_cost, oracle, lam, 0.3, 0.4, weight, rate_weight, xi, x, yd, 0.0, u_prev)
        w = scipy_plan(cost, n, u_prev)
        assert cost(v) <= cost(w) + 1e-9 * max(cost(w), 1e-12), (trial, v, w)
        np.testing.assert_allclose(v, w, rtol=0, atol=1e-5)
        steps = np.diff(np.r_[u_prev, v])
        assert np.all(np.abs(v) <= BOX + 1e-15) and np.all(np.abs(steps) <= STEP * (1 + 1e-12))
        active += int(np.any(np.abs(v) >= BOX - 1e-9) or np.any(np.abs(steps) >= STEP * (1 - 1e-9)))
        free += int(np.any((np.abs(v) < BOX - 1e-3) & (np.abs(steps) < STEP - 1e-3)))
    assert active >= 2 and free >= 2, "limits and free inputs both met: the test is not vacuous"


def test_the_horizon_plan_is_not_the_plan_of_the_tangent_at_zero():
    # The same cost with the model's tangent at u = 0 (what the law would plan if its
    # rollout kept the linearisation of the start) has another minimum.
    model, oracle = discrete_r2()
    x, yd, u_prev, n = [0.2, -0.4], [0.5] * 3, 0.3, 6
    ctrl = sr.SMPC(lam=[-0.6], gamma=0.3, sigma=0.4, u_min=-BOX, u_max=BOX, du_max=STEP, u_prev0=u_prev, horizon=n)
    v = law_plan(ctrl, model, x, yd)

    def tangent_advance(x, v):
        return [0.9 * x[0] + 0.2 * x[1], 0.5 * x[0] + 0.6 * x[1] + 0.55 * v]

    tangent = SimpleNamespace(
        r=2, advance=tangent_advance, phi=lambda xi, x, v: tangent_advance(tangent_advance(x, v), 0)[0]
    )
    for rollout, close in ((oracle, True), (tangent, False)):
        cost = functools.partial(
            horizon_cost, rollout, [-0.6], 0.3, 0.4, 0.0, 0.0, model.xi_from_state(x), x, yd, 0.0, u_prev
        )
        w = scipy_plan(cost, n, u_prev)
        assert (np.max(np.abs(v - w)) <= 1e-5) == close, (rollout is oracle, v, w)


def test_the_horizon_law_keeps_the_prediction_of_the_applied_input():
    # With the model exact (the plant itself), the prediction (7) made with f, g linearised
    # at the applied input is the plant's, s_m(k+1) = s(k+1) + gamma s(k), so the feedback
    # correction s_bar(k+1) = s(k+1) - s_m(k+1) is -gamma s(k) to rounding (the tangent
    # at any other input would leave its error in it); the turn under the steering and
    # rate limits ends on the reference.
    gamma = 0.2
    ctrl = sr.SMPC(lam=[], gamma=gamma, sigma=0.5, u_min=-0.5, u_max=0.5, du_max=0.1, horizon=8)
    res = sr.simulate(heading(), ctrl, 150, reference=math.pi / 2, x0=[0.0])
    assert np.all(np.abs(res.u) <= 0.5 + 1e-15) and np.all(np.abs(np.diff(res.u)) <= 0.1 + 1e-12)
    np.testing.assert_allclose(res.s_bar[1:], -gamma * res.s[:-1], rtol=0, atol=1e-14)
    assert np.max(np.abs(res.s_bar)) > 0.3  # the turn: s_bar is not zero, the check is not vacuous
    assert np.max(np.abs(res.u)) == pytest.approx(0.5) and abs(res.y[-1] - math.pi / 2) < 1e-9


@pytest.mark.parametrize("integral_gain", [0.0, 0.3])
def test_the_horizon_law_over_a_linearised_model_is_the_same_in_every_path(integral_gain):
    # simulate, a study's lanes and the step API (one law, a batch): the same bits.
    ctrl = sr.SMPC(
        lam=[], gamma=-0.3, sigma=0.5, u_min=-0.6, u_max=0.6, du_max=0.05, horizon=6, integral_gain=integral_gain
    )
    p, mc = uncertain_heading_runs(ctrl)
    for run in range(0, 40, 7):
        drawn = p.with_params(v=float(mc.params["v"][run]))
        again = sr.simulate(drawn, ctrl, 150, reference=0.3, model=heading())
        np.testing.assert_array_equal(again.u, mc.trajectories[run].u)
    res = sr.simulate(heading(), ctrl, 60, reference=0.3, x0=[0.1])
    law, batch = ctrl.bind(heading()), ctrl.bind(heading(), batch=3)
    for k in range(60):
        assert law.step(res.state[k], reference=0.3) == res.u[k], k
        np.testing.assert_array_equal(batch.step(np.tile(res.state[k], (3, 1)), reference=0.3), res.u[k])


def test_affine_models_are_not_linearised():
    ship = ship_ode("euler")
    assert not ship.linearised and ship.normal_form().linearised_at == ""
    xi = ship.xi_from_state([0.1, 0.01])
    assert ship.drift_gain(xi, [0.1, 0.01], at=0.7) == ship.drift_gain(xi, [0.1, 0.01])


def test_a_gain_that_vanishes_at_the_start_stops_the_run_with_its_reason():
    # y'' = u^2: g(x; v) = 2 ts^2 v is 0 at the iteration's start v = 0 (12.6's limit).
    p = StateSpace(("a", "b"), "a", rhs=("b", "u^2"), ts=0.1, method="euler")
    assert p.normal_form().g == "2*ts^2*u_lin"
    res = sr.simulate(p, sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.0), 10, reference=0.3)
    assert res.diverged and res.diverged_at == 0 and "input gain g" in res.diverged_reason


def test_zero_dynamics_find_the_equilibrium_input_of_a_model_not_affine_in_u():
    # x1' = x2, x2' = -x2 + sin(u) - 0.5 x3, x3' = -x3 + x1, y = x1: at x = (0.2, 0, 0.2),
    # sin(u_eq) = 0.1. Zeros of (A, b, c) by hand: y = x1, r = 2, the zero dynamics x3' = -x3 + x1
    # with x1 held at 0: z = -1 (stable).
    p = StateSpace(("x1", "x2", "x3"), "x1", rhs=("x2", "-x2 + sin(u) - 0.5*x3", "-x3 + x1"), ts=0.1)
    zd = sr.analysis.zero_dynamics(p, [0.2, 0.0, 0.2])
    assert zd.u_eq == pytest.approx(math.asin(0.1), rel=1e-12)
    np.testing.assert_allclose(zd.eigenvalues, [-1.0], rtol=1e-9)
    assert zd.stable
