"""Offset-free tracking, ``SMPC(integral_gain=kappa)`` (docs/theory.md, Section 14).

Checked against independent computations: the plain-Python law of ``oracle.py`` (the
estimate (14.1) written the obvious way), ``numpy.roots`` of the closed loop's
polynomial, the closed-form steady error of the paper's law, the estimate's first-order
recursion (14.2), and simulations of the ship and of a first-order speed plant with a hill.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracle import oracle_for, smpc_run

import smpc_rs as sr
from smpc_rs import analysis

SHIP = dict(ts=0.1, T=114.64, K=0.063, alpha=30.0)
#: A surface with a 20 s time constant at ts = 0.1 s: s = e(k+1) - 0.995 e(k).
LAM_20S = [-math.exp(-0.1 / 20.0)]


def ship_run(kappa, d, steps=6000, model=None, **law):
    plant = sr.models.ShipCourse(**SHIP)
    ctrl = sr.SMPC(lam=LAM_20S, **{"gamma": 0.0, "sigma": 0.5, **law}, integral_gain=kappa)
    return sr.simulate(plant, ctrl, steps, reference=0.1, disturbance=d, model=model)


# ---------------------------------------------------------------- the law itself


@pytest.mark.parametrize("kappa", [0.3, 1.0, 1.7])
@pytest.mark.parametrize("limits", [{}, {"u_min": -0.2, "u_max": 0.2}])
def test_law_equals_the_plain_python_law_step_by_step(kappa, limits):
    """simulate with a disturbance and a wrong model against oracle.SmpcLaw with the estimate."""
    plant = sr.models.ShipCourse(**SHIP)
    model = sr.models.ShipCourse(**{**SHIP, "K": 0.05, "T": 90.0})
    steps, r = 800, plant.r
    yd = 0.2 * np.sin(0.01 * np.arange(steps + r))
    d = 0.3 + 0.05 * np.cos(0.02 * np.arange(steps))
    ctrl = sr.SMPC(lam=[-0.8], gamma=0.4, sigma=0.3, weight=0.0, integral_gain=kappa, **limits)
    res = sr.simulate(plant, ctrl, steps, yd, [0.05, 0.04], None, d, model=model)
    want = smpc_run(
        oracle_for(plant), oracle_for(model), [-0.8], 0.4, 0.3, 0.0, limits.get("u_min"), limits.get("u_max"),
        steps, yd, d, [0.05, 0.04], [], integral_gain=kappa,
    )  # fmt: skip
    assert not res.diverged
    for key in ("u", "s", "s_bar", "y"):
        np.testing.assert_allclose(getattr(res, key), want[key], rtol=1e-9, atol=1e-12, err_msg=key)


def test_zero_gain_is_the_paper_law_and_positive_gain_is_not():
    """integral_gain = 0 runs the paper's law to the bit (against the oracle without the
    estimate), and a positive gain changes the run (the test can fail both ways)."""
    plant = sr.models.ShipCourse(**SHIP)
    steps = 500
    d = np.full(steps, 0.3)
    paper = sr.simulate(plant, sr.SMPC(lam=[-0.8], gamma=0.4, sigma=0.3), steps, 0.1, disturbance=d)
    zero = sr.simulate(plant, sr.SMPC(lam=[-0.8], gamma=0.4, sigma=0.3, integral_gain=0.0), steps, 0.1, disturbance=d)
    assert paper.u.tobytes() == zero.u.tobytes() and paper.y.tobytes() == zero.y.tobytes()
    want = smpc_run(oracle_for(plant), oracle_for(plant), [-0.8], 0.4, 0.3, 0.0, None, None,
                    steps, np.full(steps + 2, 0.1), d, [0.0, 0.0], [])  # fmt: skip
    np.testing.assert_allclose(zero.u, want["u"], rtol=1e-12, atol=1e-15)
    other = sr.simulate(plant, sr.SMPC(lam=[-0.8], gamma=0.4, sigma=0.3, integral_gain=0.5), steps, 0.1, disturbance=d)
    assert np.max(np.abs(other.u - zero.u)) > 1e-3


# ---------------------------------------------------------------- zero steady error


def test_paper_law_offset_matches_its_closed_form_and_the_integral_removes_it():
    """The paper's law leaves s_ss = w (1 - sigma) / (1 + gamma (1 - sigma)); kappa > 0 leaves 0."""
    plant = sr.models.ShipCourse(**SHIP)
    for gamma, sigma, d in [(0.0, 0.5, 0.3), (0.4, 0.3, 0.05), (-0.5, 0.6, -0.2)]:
        w = plant.disturbance_gain * d
        paper = ship_run(0.0, d, gamma=gamma, sigma=sigma)
        s_ss = w * (1 - sigma) / (1 + gamma * (1 - sigma))
        e_ss = s_ss / (1 + LAM_20S[0])  # s = (1 + lambda_1) e at a constant reference
        assert paper.s[-1] == pytest.approx(s_ss, rel=1e-6)
        assert paper.y[-1] - 0.1 == pytest.approx(e_ss, rel=1e-5)
        free = ship_run(0.5, d, gamma=gamma, sigma=sigma)
        assert abs(free.y[-1] - 0.1) < 1e-9 and abs(free.s[-1]) < 1e-12


@pytest.mark.parametrize("name", ["K", "T"])
@pytest.mark.parametrize("scale", [0.7, 1.3])
@pytest.mark.parametrize("kappa", [0.1, 0.5])
def test_zero_steady_error_on_the_ship_with_the_model_off_by_30_percent(name, scale, kappa):
    """Course keeping against a 0.3 rad rudder offset with the rudder's box; gamma < 0 (see
    docs/theory.md, Section 14, on gain errors and large kappa)."""
    plant = sr.models.ShipCourse(**SHIP)
    model = plant.with_params(**{name: SHIP[name] * scale})
    law = dict(lam=LAM_20S, gamma=-0.5, sigma=0.5, u_min=-0.6, u_max=0.6)
    paper = sr.simulate(plant, sr.SMPC(**law), 20000, disturbance=0.3, model=model)
    free = sr.simulate(plant, sr.SMPC(**law, integral_gain=kappa), 20000, disturbance=0.3, model=model)
    assert abs(paper.y[-1]) > 1e-5  # the offset is there without the integral
    assert np.max(np.abs(free.y[-500:])) < 1e-9
    assert np.ptp(free.u[-500:]) < 1e-12 and free.u[-1] == pytest.approx(0.3, rel=1e-9)  # u balances d


def test_zero_steady_error_with_rate_limits_and_the_horizon_law():
    """The rate law and the horizon law carry the estimate too: no offset once the limits
    are inactive at the steady state (the rate weight prices steps only). gamma <= 0: with
    an alternating pole (gamma > 0) the rate-limited one-step law can settle into a cycle
    at the rate limit, with or without the estimate."""
    model = sr.models.ShipCourse(**{**SHIP, "K": 0.05})
    for gamma, sigma in [(-0.5, 0.2), (0.0, 0.5)]:
        base = dict(gamma=gamma, sigma=sigma, u_min=-0.6, u_max=0.6)
        for extra in ({"du_max": 0.04}, {"rate_weight": 1e-11}, {"horizon": 5, "du_max": 0.04}):
            res = ship_run(0.6, 0.3, model=model, **base, **extra)
            assert not res.diverged
            assert np.max(np.abs(res.y[-200:] - 0.1)) < 1e-9, extra
            assert np.max(np.abs(np.diff(res.u[-200:]))) < 1e-9, extra  # settled, no cycle
            stuck = ship_run(0.0, 0.3, model=model, **base, **extra)
            assert abs(stuck.y[-1] - 0.1) > 1e-5, extra


def speed_plant(mass, drag=0.4, slope=0.03, ts=0.1):
    """m dv/dt = u - drag v |v| - m g sin(slope): a car's speed on a hill (r = 1)."""
    return sr.models.StateSpace(
        ["v"], "v",
        rhs=[f"(u - {drag} * v * abs(v)) / {mass} - 9.81 * sin({slope}) + d"],
        ts=ts,
    )  # fmt: skip


def test_zero_steady_error_on_a_first_order_speed_plant_with_a_hill():
    """Relative degree 1 (lam = []): the hill and a 25 % mass error leave the paper's law
    an offset and the offset-free law none."""
    plant, model = speed_plant(1000.0), speed_plant(750.0, slope=0.0)
    ctrl = dict(lam=[], gamma=0.3, sigma=0.5)
    paper = sr.simulate(plant, sr.SMPC(**ctrl), 3000, reference=20.0, x0=[15.0], model=model)
    free = sr.simulate(plant, sr.SMPC(**ctrl, integral_gain=0.8), 3000, reference=20.0, x0=[15.0], model=model)
    assert abs(paper.y[-1] - 20.0) > 1e-3
    assert np.max(np.abs(free.y[-100:] - 20.0)) < 1e-9


# ---------------------------------------------------------------- the estimate (14.2)


def test_estimate_is_the_first_order_filter_of_w_even_while_saturated():
    """Exact model: d^(k+1) = (1 - kappa) d^(k) + kappa w(k) whatever the input, so the
    estimate does not wind up while the box holds the rudder."""
    plant = sr.models.ShipCourse(**SHIP)
    kappa, steps = 0.4, 60
    d = 0.3 + 0.2 * np.sin(0.3 * np.arange(steps))
    law = sr.SMPC(lam=[-0.8], gamma=0.5, sigma=0.5, u_min=-0.05, u_max=0.05, integral_gain=kappa).bind(plant)
    xi, w = np.array([0.3, 0.31]), plant.disturbance_gain * d
    oracle = oracle_for(plant)
    d_hat, saturated = 0.0, 0
    for k in range(steps):
        u = law.step(xi, reference=0.0)
        saturated += abs(u) == 0.05
        (memory,) = law.state["memory"]  # one lane: [s_m, p] (from k = 1), then d^(k)
        assert memory[-1] == pytest.approx(d_hat, rel=1e-9, abs=1e-15)  # s - p cancels to ~1e-16 |s|
        d_hat = (1 - kappa) * d_hat + kappa * w[k]
        xi = np.array([xi[1], oracle.f(xi, []) + oracle.g(xi, []) * u + w[k]])
    assert saturated > 10


def test_sliding_response_with_the_integral_reproduces_simulate():
    plant = sr.models.ShipCourse(**SHIP)
    rng = np.random.default_rng(4)
    d = rng.normal(0.0, 0.2, 400) + 0.1
    for gamma, sigma, kappa in [(0.4, 0.3, 0.5), (-0.6, 0.7, 1.5), (0.0, 0.0, 1.0)]:
        res = sr.simulate(plant, sr.SMPC(lam=[-0.8], gamma=gamma, sigma=sigma, integral_gain=kappa), 400,
                          x0=[0.02, 0.03], disturbance=d)  # fmt: skip
        want = analysis.sliding_response(gamma, sigma, plant.disturbance_gain * d, res.s[0], integral_gain=kappa)
        np.testing.assert_allclose(res.s, want[:-1], atol=1e-13)


# ---------------------------------------------------------------- poles and region


@settings(max_examples=300, deadline=None)
@given(
    gamma=st.floats(-0.99, 0.99),
    sigma=st.floats(0.0, 0.99),
    kappa=st.floats(0.0, 1.999),
)
def test_poles_and_region_against_numpy_roots(gamma, sigma, kappa):
    poly = analysis.characteristic_polynomial(gamma, sigma, integral_gain=kappa)
    expected = np.polymul([1.0, gamma, -gamma * sigma], [1.0, kappa - 1.0]) if kappa > 0 else None
    if expected is not None:
        np.testing.assert_allclose(poly, expected, atol=1e-15)
    roots = np.roots(poly)
    poles = analysis.sliding_poles(gamma, sigma, integral_gain=kappa)
    assert len(poles) == (3 if kappa > 0 else 2)
    np.testing.assert_allclose(
        np.sort_complex(poles.astype(complex)), np.sort_complex(roots.astype(complex)), atol=1e-7
    )
    assert np.all(np.diff(np.abs(poles)) <= 1e-12)  # dominant first
    radius = np.max(np.abs(roots))
    assert analysis.spectral_radius(gamma, sigma, integral_gain=kappa) == pytest.approx(radius, abs=1e-7)
    if abs(radius - 1.0) > 1e-6:
        assert analysis.is_stable(gamma, sigma, integral_gain=kappa) == (radius < 1.0)


def test_region_against_simulation_near_the_estimate_boundary():
    """kappa near 2 (the estimate's pole near -1) is stable, as predicted; the paper's
    unstable points stay unstable with the estimate."""
    plant = sr.models.ShipCourse(**SHIP)
    d = 0.05 * np.random.default_rng(1).normal(size=3000)
    for gamma, sigma, kappa in [(0.3, 0.5, 1.98), (0.0, 0.2, 1.99), (0.8, 0.5, 0.5), (0.9, 0.3, 1.9)]:
        res = sr.simulate(plant, sr.SMPC(lam=[-0.8], gamma=gamma, sigma=sigma, integral_gain=kappa), 3000,
                          disturbance=d, divergence_threshold=1e3)  # fmt: skip
        assert res.diverged == (not analysis.is_stable(gamma, sigma, integral_gain=kappa)), (gamma, sigma, kappa)
    grid = analysis.stability_region([0.3, 0.8], [0.5], integral_gain=1.5)
    assert grid.tolist() == [[True], [False]]


# ---------------------------------------------------------------- checkpoints and errors


@pytest.mark.parametrize("extra", [{}, {"du_max": 0.04, "u_max": 0.6, "u_min": -0.6}, {"horizon": 4, "u_max": 0.6}])
def test_checkpoint_continues_the_offset_free_law_exactly(extra):
    plant = sr.models.ShipCourse(**SHIP)
    ctrl = sr.SMPC(lam=[-0.8], gamma=0.3, sigma=0.5, integral_gain=0.7, **extra)
    a, b = ctrl.bind(plant), ctrl.bind(plant)
    oracle, xi = oracle_for(plant), np.array([0.1, 0.12])
    w = plant.disturbance_gain * 0.3
    for k in range(40):
        if k == 20:
            b.set_state(a.state)
        u = a.step(xi, reference=0.0)
        if k >= 20:
            assert b.step(xi, reference=0.0) == u
        xi = np.array([xi[1], oracle.f(xi, []) + oracle.g(xi, []) * u + w])


@pytest.mark.parametrize("bad", [-0.1, 2.0, 2.5, math.nan, math.inf])
def test_integral_gain_outside_its_range_is_refused(bad):
    with pytest.raises(sr.ParameterError, match=r"integral_gain") as info:
        sr.SMPC(lam=[-0.5], integral_gain=bad)
    assert "[0, 2)" in str(info.value)
    with pytest.raises(sr.ParameterError, match=r"integral_gain"):
        analysis.sliding_poles(0.5, 0.5, integral_gain=bad)
