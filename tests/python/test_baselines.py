"""Reaching-law and boundary-layer SMC against an independent NumPy implementation, and
the chattering metrics against plain NumPy."""

import math

import numpy as np
import pytest
from oracle import numpy_metrics, oracle_for, reaching_law_oracle

import smpc_rs as sr

STEPS = 400


CASES = [
    (sr.models.ShipCourse(), [-0.05, 0.0], [], 0.1, {"K": 0.07}),
    (sr.models.Manipulator(), [0.3, 0.31], [], 0.01, {"b": 0.4}),
    (sr.models.InternalBenchmark(), [0.2, -0.1], [0.3, -0.2], 0.1, {"b0": 1.2}),
]


@pytest.mark.parametrize("phi", [None, 0.02])
@pytest.mark.parametrize("plant, x0, eta0, ts, mismatch", CASES, ids=["ship", "manipulator", "internal"])
def test_baselines_match_the_oracle(plant, x0, eta0, ts, mismatch, phi):
    yd = 0.1 * np.sin(0.05 * np.arange(STEPS + 2))
    d = 0.05 + 0.02 * np.cos(0.3 * np.arange(STEPS))
    model = plant.with_params(**mismatch)
    q, eps = 2.0, 0.05
    if phi is None:
        ctrl = sr.ReachingLawSMC(lam=[-0.6], q=q, eps=eps, ts=ts)
    else:
        ctrl = sr.BoundaryLayerSMC(lam=[-0.6], q=q, eps=eps, ts=ts, phi=phi)
    res = sr.simulate(plant, ctrl, STEPS, yd, x0, eta0 or None, d, model=model)
    u, s = reaching_law_oracle(
        oracle_for(plant), oracle_for(model), [-0.6], q, eps, ts, phi, None, None, yd, d, x0, eta0
    )
    np.testing.assert_allclose(res.u, u, rtol=1e-9, atol=1e-12 * np.max(np.abs(u)))
    np.testing.assert_allclose(res.s, s, rtol=1e-9, atol=1e-14)
    assert np.all(res.s_bar == 0.0)
    # The same controller runs in monte_carlo: run 0 without draws is this run.
    mc = sr.monte_carlo(
        plant, ctrl, STEPS, 1, yd, x0, eta0 or None, sr.disturbance.Sequence(d), model=model, record=[0]
    )
    np.testing.assert_array_equal(mc.trajectories[0].u, res.u)


@pytest.mark.parametrize("phi", [None, 0.02])
@pytest.mark.parametrize("plant, x0, eta0, ts, mismatch", CASES, ids=["ship", "manipulator", "internal"])
def test_rate_limited_baselines_match_the_oracle(plant, x0, eta0, ts, mismatch, phi):
    yd = 0.1 * np.sin(0.05 * np.arange(STEPS + 2))
    d = 0.05 + 0.02 * np.cos(0.3 * np.arange(STEPS))
    model = plant.with_params(**mismatch)
    free = sr.simulate(plant, sr.ReachingLawSMC(lam=[-0.6], q=2.0, eps=0.05, ts=ts), STEPS, yd, x0, eta0 or None, d)
    du_max = 0.1 * float(np.max(np.abs(np.diff(free.u))))
    limits = dict(u_min=-0.8 * float(np.max(np.abs(free.u))), du_max=du_max, du_min=-0.7 * du_max, u_prev0=0.1)
    common = dict(lam=[-0.6], q=2.0, eps=0.05, ts=ts, **limits)
    ctrl = sr.ReachingLawSMC(**common) if phi is None else sr.BoundaryLayerSMC(phi=phi, **common)
    res = sr.simulate(plant, ctrl, STEPS, yd, x0, eta0 or None, d, model=model)
    u, s = reaching_law_oracle(
        oracle_for(plant), oracle_for(model), [-0.6], q=2.0, eps=0.05, ts=ts, phi=phi, u_max=None, yd=yd, d=d,
        x0=x0, eta0=eta0, **limits,
    )  # fmt: skip
    np.testing.assert_allclose(res.u, u, rtol=1e-9, atol=1e-12 * np.max(np.abs(u)))
    np.testing.assert_allclose(res.s, s, rtol=1e-9, atol=1e-14)
    du = np.diff(np.r_[limits["u_prev0"], res.u])
    assert np.all(du <= du_max * (1 + 1e-12)) and np.all(du >= -0.7 * du_max * (1 + 1e-12))
    assert np.sum(np.isclose(np.abs(du), du_max) | np.isclose(du, -0.7 * du_max)) >= 5, "rate limit never active"


def test_reaching_law_reaches_the_surface_as_gao_says():
    """Exact model, no disturbance: s(k+1) = (1 - q ts) s(k) - eps ts sgn(s(k)) to rounding."""
    ship = sr.models.ShipCourse()
    q, eps, ts = 3.0, 0.01, 0.1
    res = sr.simulate(ship, sr.ReachingLawSMC(lam=[-0.5], q=q, eps=eps, ts=ts), 100, 0.0, [-0.05, 0.0])
    want = (1 - q * ts) * res.s[:-1] - eps * ts * np.sign(res.s[:-1])
    np.testing.assert_allclose(res.s[1:], want, rtol=0, atol=1e-13)


def test_bounds_and_sweep_over_baseline_parameters():
    ship = sr.models.ShipCourse()
    ctrl = sr.BoundaryLayerSMC(lam=[-0.5], q=2.0, eps=0.05, ts=0.1, phi=0.01, u_min=-0.6, u_max=0.6)
    res = sr.simulate(ship, ctrl, 300, 0.0, [-0.05, 0.0], None, 0.05)
    assert np.max(np.abs(res.u)) <= 0.6 and np.any(np.abs(res.u) == 0.6)
    sw = sr.sweep(
        ship, ctrl, grid={"q": [1.0, 5.0], "phi": [0.01, 0.1]}, runs=8, steps=200, x0=[-0.05, 0.0], disturbance=0.05
    )
    assert [p["q"] for p in sw.points] == [1.0, 1.0, 5.0, 5.0]
    assert isinstance(sw.results, list) and len(sw.aggregate()) == 4
    assert repr(ctrl).startswith(
        "BoundaryLayerSMC(lam=[-0.5], q=2.0, eps=0.05, ts=0.1, u_min=-0.6, u_max=0.6, phi=0.01"
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(q=0.0), r"q must be a finite number > 0, got 0"),
        (dict(q=20.0), r"q must be < 1 / ts = 10 \(so that 1 - q ts > 0\), got 20"),
        (dict(eps=-1.0), r"eps must be a finite number >= 0, got -1"),
        (dict(ts=0.0), r"ts must be a finite number > 0, got 0"),
        (dict(phi=0.0), r"phi must be a finite number > 0, got 0"),
        (dict(lam=[2.0]), r"not Schur"),
        (dict(u_min=1.0, u_max=0.0), r"u_min must be <= u_max = 0, got 1"),
    ],
)
def test_baseline_validation(kwargs, message):
    args = dict(lam=[-0.5], q=2.0, eps=0.1, ts=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        sr.ReachingLawSMC(**args)


@pytest.mark.parametrize("transient, fc", [(0, 0.25), (150, 0.1), (397, 0.4)])
def test_chattering_metrics_match_numpy(transient, fc):
    ib = sr.models.InternalBenchmark()
    res = sr.simulate(
        ib, sr.ReachingLawSMC(lam=[-0.6], q=2.0, eps=0.3, ts=0.1), STEPS, 0.1, [0.2, 0.0], [0.3, -0.2], np.zeros(STEPS)
    )
    got = res.metrics(transient=transient, hf_cutoff=fc)
    want = numpy_metrics(res, transient, fc)
    assert set(got) == set(want)
    for name in want:
        assert got[name] == pytest.approx(want[name], rel=1e-10, abs=1e-15, nan_ok=True), name
    # the Monte Carlo metrics are the same numbers
    mc = sr.monte_carlo(
        ib,
        sr.ReachingLawSMC(lam=[-0.6], q=2.0, eps=0.3, ts=0.1),
        STEPS,
        1,
        0.1,
        [0.2, 0.0],
        [0.3, -0.2],
        0.0,
        transient=transient,
        hf_cutoff=fc,
    )
    for name in want:
        assert mc.metrics[name][0] == got[name] or (math.isnan(got[name]) and math.isnan(mc.metrics[name][0]))


def test_a_sign_law_chatters_and_the_boundary_layer_does_not():
    """A pure sign law switches every step near the surface (du changes sign each step, most of the
    energy at high frequency); a boundary layer wide enough removes it."""
    ship = sr.models.ShipCourse()
    sign = sr.simulate(
        ship, sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1), 2000, 0.0, [-0.05, 0.0], None, 0.05
    )
    layer = sr.simulate(
        ship, sr.BoundaryLayerSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, phi=0.01), 2000, 0.0, [-0.05, 0.0], None, 0.05
    )
    ms, ml = sign.metrics(), layer.metrics()
    assert ms["du_sign_changes"] > 900 and ml["du_sign_changes"] < 10
    assert ms["tv_u"] > 100 * ml["tv_u"]
