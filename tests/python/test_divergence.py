"""A run that goes non-finite stops, is flagged, and leaves NaN behind: nothing crashes."""

import numpy as np

import smpc_rs as sr


def test_zero_model_gain_is_flagged_at_step_0():
    plant = sr.models.InternalBenchmark(b0=0.0, b1=0.0)
    res = sr.simulate(plant, sr.SMPC(lam=[-0.5]), steps=20, x0=[0.1, 0.0], disturbance=0.1)
    assert res.diverged and res.diverged_at == 0
    assert res.diverged_reason == "zero or non-finite input gain g"
    assert np.all(np.isnan(res.y)) and np.all(np.isnan(res.u)) and np.all(np.isnan(res.eta))
    np.testing.assert_array_equal(res.d, np.full(20, 0.1))


def test_overflow_from_a_wrong_model_is_flagged_where_it_happens():
    """The controller believes the rudder acts the wrong way round (K of the wrong sign):
    the loop is unstable, grows geometrically and overflows; the run stops there."""
    ship = sr.models.ShipCourse()
    wrong = ship.with_params(K=-0.063)
    res = sr.simulate(ship, sr.SMPC(lam=[-0.5]), steps=5000, x0=[-0.05, 0.0], disturbance=0.05, model=wrong)
    assert res.diverged
    k = res.diverged_at
    assert 0 < k < 5000
    assert res.diverged_reason in ("non-finite state", "non-finite sliding variable s", "non-finite input")
    assert np.all(np.isfinite(res.y[:k])) and np.all(np.isfinite(res.u[:k]))
    assert np.all(np.isnan(res.y[k:])) and np.all(np.isnan(res.u[k:])) and np.all(np.isnan(res.s[k:]))
    assert np.max(np.abs(res.y[:k])) > 1e10, "the run really did blow up before stopping"


def test_huge_initial_state_overflows_in_the_law():
    ship = sr.models.ShipCourse()
    res = sr.simulate(ship, sr.SMPC(lam=[-0.5]), steps=5, x0=[-1e300, 1e300])
    assert res.diverged and res.diverged_at == 0 and res.diverged_reason == "non-finite input"


def test_an_overflowing_sliding_variable_stops_the_run_even_when_the_limits_keep_u_finite():
    """A reference at the largest double overflows s (6); the box and the rate limit would
    clip the law's infinite input to a finite one, so the run stops on s itself."""
    ship = sr.models.ShipCourse()
    for limits in ({"u_min": -0.6, "u_max": 0.6}, {"du_max": 0.1}, {"du_max": 0.1, "horizon": 3}):
        for reference in (np.finfo(float).max, -np.finfo(float).max):
            res = sr.simulate(ship, sr.SMPC(lam=[0.08], **limits), steps=4, reference=reference)
            assert res.diverged and res.diverged_at == 0, limits
            assert res.diverged_reason == "non-finite sliding variable s"
            assert np.all(np.isnan(res.s)) and np.all(np.isnan(res.u))
    # a large but finite s is not a divergence
    res = sr.simulate(ship, sr.SMPC(lam=[0.08], u_min=-0.6, u_max=0.6), steps=4, reference=1e300)
    assert not res.diverged and np.all(np.isfinite(res.s)) and np.all(np.abs(res.u) == 0.6)
