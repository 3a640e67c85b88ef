"""simulate against the independent plain-Python oracle of eqs. (3)-(13) (tests/oracle.py)."""

import math

import numpy as np
import pytest
from oracle import oracle_for, smpc_run

import smpc_rs as sr

STEPS = 300

PLANTS = {
    "ship": (sr.models.ShipCourse(), [-0.05, 0.0], None, {"K": 0.07, "T": 100.0}),
    "manipulator": (sr.models.Manipulator(), [0.3, 0.31], None, {"m": 1.05, "b": 0.45}),
    "internal": (sr.models.InternalBenchmark(), [0.2, -0.1], [0.3, -0.2], {"b0": 1.3, "a1": 0.4, "c2": 0.3}),
    "non_minimum_phase": (sr.models.NonMinimumPhase(c=1.01), [0.1, 0.0], [0.2], {"a": 0.35}),
}


def reference(r, ts):
    k = np.arange(STEPS + r)
    return 0.1 * np.sin(2 * np.pi * k * ts / 5.0) + 0.02


def gain_scale(plant, x0, eta0):
    """g at the initial state: weights are meaningful relative to g^2."""
    return plant.drift_gain(x0, eta0 or [])[1]


CASES = {
    # name: (weight factor on g^2, bound factor on the unbounded law's typical |u|, mismatch)
    "law14": (0.0, None, False),
    "weighted": (0.7, None, False),
    "bounded": (0.0, 0.5, False),
    "weighted_bounded_mismatch": (0.3, 0.5, True),
    "mismatch": (0.0, None, True),
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("name", PLANTS)
def test_simulate_matches_oracle(name, case):
    plant, x0, eta0, mismatch_params = PLANTS[name]
    weight_factor, bound_factor, mismatch = CASES[case]
    model = plant.with_params(**mismatch_params) if mismatch else plant
    ts = plant.params.get("ts", 0.1)
    yd = reference(plant.r, ts)
    d = 0.05 + 0.02 * np.cos(0.37 * np.arange(STEPS))
    g0 = gain_scale(model, x0, eta0)
    weight = weight_factor * g0 * g0
    u_min = u_max = None
    if bound_factor is not None:
        free = sr.simulate(plant, sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3), STEPS, yd, x0, eta0, d, model)
        limit = bound_factor * float(np.max(np.abs(free.u)))
        u_min, u_max = -limit, 1.5 * limit
    ctrl = sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3, weight=weight, u_min=u_min, u_max=u_max)
    res = sr.simulate(plant, ctrl, steps=STEPS, reference=yd, x0=x0, eta0=eta0, disturbance=d, model=model)

    want = smpc_run(
        oracle_for(plant),
        oracle_for(model),
        [-0.6],
        0.4,
        0.3,
        weight,
        u_min,
        u_max,
        STEPS,
        yd,
        d,
        x0,
        eta0 or [0.0] * plant.eta_dim,
    )
    assert not res.diverged
    for key in ("y", "u", "s", "s_bar", "x", "eta"):
        got = getattr(res, key)
        assert got.shape == want[key].shape, key
        scale = max(1e-300, float(np.max(np.abs(want[key]))) if want[key].size else 1.0)
        np.testing.assert_allclose(got, want[key], rtol=1e-9, atol=1e-12 * scale, err_msg=key)
    np.testing.assert_array_equal(res.y_ref, yd[:STEPS])
    np.testing.assert_array_equal(res.d, d)
    if bound_factor is not None:
        assert np.all(res.u >= u_min) and np.all(res.u <= u_max)
        assert np.any(res.u == u_min) or np.any(res.u == u_max), "bounds never active: test would be vacuous"
    if weight > 0:
        plain = sr.simulate(
            plant, sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3, u_min=u_min, u_max=u_max), STEPS, yd, x0, eta0, d, model
        )
        assert not np.allclose(plain.u, res.u), "weight had no effect: test would be vacuous"


def test_r1_plant_free_surface_is_the_error():
    """For a constant reference and lam = [] ... r = 1 is not a built-in plant yet; check lam=[] is rejected
    for r = 2 with a message naming lam."""
    with pytest.raises(ValueError, match=r"lam has length 0.*r - 1 = 1"):
        sr.simulate(sr.models.ShipCourse(), sr.SMPC(lam=[]), steps=10)


def test_paper_example_sliding_variable_recursion():
    """Eq. (16) from Python too, on the paper's Example 1: s(k+1) = -gamma s(k) - sigma s_bar(k) + w(k)."""
    ship = sr.models.ShipCourse()
    gamma, sigma = 0.5, 0.5
    res = sr.simulate(ship, sr.SMPC(lam=[-0.5], gamma=gamma, sigma=sigma), 500, 0.0, [-0.05, 0.0], None, 0.05)
    w = ship.disturbance_gain * res.d
    pred = -gamma * res.s[:-1] - sigma * res.s_bar[:-1] + w[:-1]
    np.testing.assert_allclose(res.s[1:], pred, rtol=0, atol=1e-13)
    assert math.isclose(ship.disturbance_gain, -(0.1**2) * 0.063 / 114.64, rel_tol=1e-15)


def test_theorem1_counterexample_gamma_08_sigma_05_diverges():
    """Eq. (16) with (18) gives s(k+1) + gamma s(k) - gamma sigma s(k-1) = w(k) - sigma w(k-1):
    characteristic polynomial z^2 + gamma z - gamma sigma, not the paper's z = sigma. For
    gamma = 0.8, sigma = 0.5 (inside the paper's (0, 1)^2) its root -1.148 lies outside the
    unit circle, so Theorem 1 fails: |s| grows by that factor per step, with the exact model."""
    gamma, sigma = 0.8, 0.5
    root = (-gamma - math.sqrt(gamma**2 + 4 * gamma * sigma)) / 2
    assert abs(root) > 1.1
    res = sr.simulate(
        sr.models.ShipCourse(), sr.SMPC(lam=[-0.5], gamma=gamma, sigma=sigma), 60, 0.0, [-0.05, 0.0], None, 0.05
    )
    # After the other root (0.348) has died out, each step multiplies s by the dominant root.
    ratio = res.s[31:60] / res.s[30:59]
    np.testing.assert_allclose(ratio, root, rtol=1e-6)
    assert abs(res.s[59]) > 1e3 * abs(res.s[0])
