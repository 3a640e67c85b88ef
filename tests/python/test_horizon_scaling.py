"""The horizon law in the input's own units (docs/theory.md, Section 11.6; issue #25,
"extreme but valid scales").

A ship whose gain is ``2^e`` times the paper's, with its limits, disturbance and initial
input scaled by ``2^-e`` and its weights by ``2^(-2 e)``, is the paper's ship in other
units: its inputs must be ``2^-e`` times the paper ship's, bit for bit, and its course the
same bits. Before, the QP's tolerances assumed inputs of order 1 (``e = 50``: the law
steered the ship away from its reference), and ``|g|`` above about ``1e154`` or below
about ``1e-154`` (and a rate weight of ``1e308``) made the run "diverge at step 0:
non-finite input".
"""

import math

import numpy as np
import pytest

import smpc_rs as sr

TS, K, T = 0.1, 0.063, 114.64
RUDDER, RATE = math.radians(35.0), math.radians(2.32) * TS
G = TS * TS * K / T  # the ship's gain in (26)


def course_change(e, *, weights, horizon, gamma, sigma, integral_gain, model_error):
    """S2's course change on the ship with gain ``2^e`` times the paper's, every input
    quantity in the matching units."""
    scale = 2.0**e
    unit = 1.0 / scale  # the input's unit
    plant = sr.models.ShipCourse(ts=TS, K=K * scale)
    model = sr.models.ShipCourse(ts=TS, K=K * scale * model_error, T=T * 1.05)
    g = G * scale
    weight, rate_weight = (w * g * g for w in weights)
    ctrl = sr.SMPC(
        lam=[-0.95],
        gamma=gamma,
        sigma=sigma,
        weight=weight,
        rate_weight=rate_weight,
        horizon=horizon,
        integral_gain=integral_gain,
        u_min=-RUDDER * unit,
        u_max=RUDDER * unit,
        du_max=RATE * unit,
        u_prev0=0.01 * unit,
    )
    return sr.simulate(plant, ctrl, steps=300, reference=0.2, disturbance=0.02 * unit, model=model)


@pytest.mark.parametrize("e", [-512, -300, -40, 30, 50, 256, 768])
@pytest.mark.parametrize(
    "law",
    [
        dict(weights=(0.0, 0.0), horizon=10, gamma=0.0, sigma=0.0, integral_gain=0.0, model_error=1.0),
        dict(weights=(0.3, 0.5), horizon=8, gamma=0.4, sigma=0.3, integral_gain=0.0, model_error=1.2),
        dict(weights=(0.0, 2.0), horizon=12, gamma=-0.5, sigma=0.2, integral_gain=0.3, model_error=0.8),
    ],
)
def test_a_ship_in_other_units_gets_the_same_plan_bit_for_bit(e, law):
    if law["weights"] != (0.0, 0.0) and abs(e) > 400:
        # weights of g^2 times these leave the doubles' normal range (the user cannot
        # write them down)
        law = {**law, "weights": (0.0, 0.0)}
    base = course_change(0, **law)
    other = course_change(e, **law)
    assert not base.diverged and not other.diverged, other.diverged_reason
    assert np.all(np.abs(base.u) <= RUDDER)
    assert np.array_equal(other.u, base.u * 2.0**-e)
    assert np.array_equal(other.y, base.y)
    # the manoeuvre happened: the box and the rate limit were active
    assert np.isclose(np.max(np.abs(base.u)), RUDDER) and np.isclose(np.max(np.abs(np.diff(base.u))), RATE)


@pytest.mark.parametrize("K_ship", [K * 1e160, K * 1e-160, K * 1e300, K * 1e-300])
def test_extreme_gains_give_the_plan_of_the_same_ship_in_units_near_one(K_ship):
    # not a power of two: the nearest power-of-two unit puts the law into range, and the
    # plan is the same as that of the ship scaled to the nearby gain, to rounding
    e = round(math.log2(K_ship / K))
    near = sr.models.ShipCourse(ts=TS, K=K_ship * 2.0**-e)
    far = sr.models.ShipCourse(ts=TS, K=K_ship)
    laws = [
        sr.SMPC(lam=[-0.95], horizon=10, u_min=-RUDDER * u, u_max=RUDDER * u, du_max=RATE * u) for u in (1.0, 2.0**-e)
    ]
    a = sr.simulate(near, laws[0], steps=300, reference=0.2)
    b = sr.simulate(far, laws[1], steps=300, reference=0.2)
    assert not b.diverged, b.diverged_reason
    np.testing.assert_allclose(b.u * 2.0**e, a.u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b.y, a.y, rtol=1e-12, atol=1e-15)


def test_extreme_gains_of_a_state_space_model_that_advances_itself():
    # the input column's state entries dPhi/du are scaled with g (11.5, 11.6)
    def euler_ship(scale):
        return sr.models.StateSpace(
            ("psi", "r"),
            "psi",
            rhs=("r", "(K * (u + d) - r) / T"),
            ts=TS,
            method="euler",
            substeps=1,
            params={"K": K * scale, "T": T},
        )

    u = 2.0**-600
    ctrl = [sr.SMPC(lam=[-0.95], horizon=10, u_min=-RUDDER * s, u_max=RUDDER * s, du_max=RATE * s) for s in (1.0, u)]
    a = sr.simulate(euler_ship(1.0), ctrl[0], steps=200, reference=0.2)
    b = sr.simulate(euler_ship(1.0 / u), ctrl[1], steps=200, reference=0.2)
    assert not b.diverged, b.diverged_reason
    np.testing.assert_allclose(b.u / u, a.u, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("rate_weight", [1e300, 1e308, np.finfo(float).max])
def test_a_huge_rate_weight_holds_the_input(rate_weight):
    # the rate term outweighs tracking by 1e300 and more: the plan holds u(k-1); the
    # one-step rate-weighted law (the same cost at N = 1) does the same
    common = dict(lam=[-0.95], rate_weight=rate_weight, u_min=-RUDDER, u_max=RUDDER, u_prev0=0.1)
    ship = sr.models.ShipCourse(ts=TS)
    horizon = sr.simulate(ship, sr.SMPC(horizon=10, **common), steps=100, reference=0.2)
    one_step = sr.simulate(ship, sr.SMPC(**common), steps=100, reference=0.2)
    assert not horizon.diverged, horizon.diverged_reason
    np.testing.assert_allclose(horizon.u, 0.1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(horizon.u, one_step.u, rtol=0, atol=1e-12)
