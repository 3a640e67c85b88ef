"""smpc_rs.analysis and smpc_rs.apps.stability_map against independent computations and the Rust engine.

The theory (docs/theory.md): with the exact model, weight 0 and no bounds, any plant in
form (1) gives s(k+1) + gamma s(k) - gamma sigma s(k-1) = w(k) - sigma w(k-1), with
characteristic polynomial z^2 + gamma z - gamma sigma, stable iff gamma (1 + sigma) < 1.
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import analysis
from smpc_rs.apps import stability_map

PLANTS = {
    "ShipCourse": (sr.models.ShipCourse(ts=0.1), [-0.05, 0.0], None),
    "Manipulator": (sr.models.Manipulator(), [0.1, 0.0], None),
    "InternalBenchmark": (sr.models.InternalBenchmark(), [0.2, -0.1], [0.1, -0.1]),
}
LAM = [-0.5]
# (gamma, sigma): alternating real poles, the unstable counterexample, a complex pair, real positive poles.
POLE_CASES = [(0.5, 0.5), (0.8, 0.5), (-0.6, 0.8), (-0.8, 0.1)]


def ctrl(gamma, sigma):
    return sr.SMPC(lam=LAM, gamma=gamma, sigma=sigma, weight=0.0)


def assert_same_roots(a, b, atol):
    """The two 2-element root sets agree up to order."""
    a, b = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    err = min(np.max(np.abs(a - b)), np.max(np.abs(a - b[::-1])))
    assert err <= atol, (a, b)


# ---------------------------------------------------------------- poles


@pytest.mark.parametrize("gamma", np.linspace(-0.95, 0.95, 13))
@pytest.mark.parametrize("sigma", [0.0, 0.1, 0.37, 0.8, 0.99])
def test_poles_are_the_roots_of_the_characteristic_polynomial(gamma, sigma):
    poles = analysis.sliding_poles(gamma, sigma)
    assert poles.shape == (2,)
    assert_same_roots(poles, np.roots([1.0, gamma, -gamma * sigma]), atol=1e-12)
    np.testing.assert_array_equal(analysis.characteristic_polynomial(gamma, sigma), [1.0, gamma, -gamma * sigma])
    # documented order: dominant first; real dtype exactly when the discriminant is >= 0
    assert abs(poles[0]) >= abs(poles[1]) - 1e-15
    assert np.isrealobj(poles) == (gamma * gamma + 4 * gamma * sigma >= 0)
    if np.iscomplexobj(poles):
        assert poles[0].imag > 0 and poles[1] == np.conj(poles[0])
    assert analysis.spectral_radius(gamma, sigma) == pytest.approx(np.max(np.abs(np.roots([1, gamma, -gamma * sigma]))))


def test_pole_shapes_by_sign_of_gamma():
    """gamma > 0: opposite signs, the negative one dominant (alternating); gamma < 0: real positive
    poles if sigma <= -gamma / 4 (monotone), else a complex pair of modulus sqrt(-gamma sigma)."""
    z = analysis.sliding_poles(0.5, 0.5)
    assert z[0] < 0 < z[1]
    np.testing.assert_allclose(z, [(-1 - math.sqrt(5)) / 4, (-1 + math.sqrt(5)) / 4], rtol=1e-15)
    z = analysis.sliding_poles(-0.8, 0.2)  # sigma = -gamma / 4: double root at -gamma / 2
    np.testing.assert_allclose(z, [0.4, 0.4], rtol=1e-12)
    z = analysis.sliding_poles(-0.8, 0.1)
    assert np.isrealobj(z) and z[0] > z[1] > 0
    z = analysis.sliding_poles(-0.6, 0.8)
    assert np.iscomplexobj(z)
    np.testing.assert_allclose(np.abs(z), math.sqrt(0.48), rtol=1e-14)
    np.testing.assert_array_equal(analysis.sliding_poles(0.0, 0.7), [0.0, 0.0])
    assert np.isrealobj(analysis.sliding_poles(0.3, 0.0)) and analysis.sliding_poles(0.3, 0.0)[0] == -0.3


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("gamma,sigma", POLE_CASES)
def test_poles_match_the_sliding_variable_of_simulate(name, gamma, sigma):
    """The recursion holds for any plant in form (1) with the exact model: an AR(2) fit of the
    simulated s recovers the poles, and s(k+1) / s(k) tends to the dominant real pole."""
    plant, x0, eta0 = PLANTS[name]
    res = sr.simulate(plant, ctrl(gamma, sigma), 40, 0.0, x0, eta0, 0.0)
    s = res.s
    assert not res.diverged and abs(s[0]) > 1e-3
    X = np.column_stack([s[1:-1], s[:-2]])
    (a1, a2), *_ = np.linalg.lstsq(X, s[2:], rcond=None)
    np.testing.assert_allclose([a1, a2], [-gamma, gamma * sigma], atol=1e-9)
    fitted = np.roots([1.0, -a1, -a2])
    assert_same_roots(fitted, analysis.sliding_poles(gamma, sigma), atol=1e-6)
    poles = analysis.sliding_poles(gamma, sigma)
    if np.isrealobj(poles):
        ratio = s[26:36] / s[25:35]
        np.testing.assert_allclose(ratio, poles[0], rtol=1e-7)


# ---------------------------------------------------------------- stability region


def test_is_stable_agrees_with_root_moduli_away_from_the_boundary():
    checked = 0
    for gamma in np.linspace(-0.99, 0.99, 67):
        for sigma in np.linspace(0.0, 0.99, 34):
            rho = np.max(np.abs(np.roots([1.0, gamma, -gamma * sigma])))
            if abs(rho - 1.0) < 1e-6:
                continue
            assert analysis.is_stable(gamma, sigma) == (rho < 1.0), (gamma, sigma, rho)
            assert analysis.is_stable(gamma, sigma) == (gamma * (1 + sigma) < 1)
            checked += 1
    assert checked > 2200


def test_stability_region_boundary_and_closed_form():
    gammas, sigmas = np.linspace(-0.9, 0.9, 19), np.linspace(0.0, 0.9, 10)
    region = analysis.stability_region(gammas, sigmas)
    assert region.shape == (19, 10) and region.dtype == bool
    np.testing.assert_array_equal(region, gammas[:, None] * (1 + sigmas[None, :]) < 1)
    assert region[gammas <= 0].all()  # gamma <= 0 is always stable in the allowed range
    # exactly on the boundary the root -1 is on the unit circle: not strictly stable
    for sigma in (0.0, 0.5, 0.75):
        gamma = analysis.stability_boundary(sigma)
        assert gamma == 1 / (1 + sigma)
        if gamma < 1:
            assert np.min(np.abs(analysis.sliding_poles(gamma, sigma) + 1)) < 1e-12
    assert analysis.is_stable(0.5, 0.999) and not analysis.is_stable(0.51, 0.97)
    np.testing.assert_allclose(analysis.stability_boundary([0.0, 0.5]), [1.0, 2 / 3])


def test_counterexample_gamma_08_sigma_05_grows_by_the_predicted_factor():
    """Inside the paper's (0, 1)^2 but gamma (1 + sigma) = 1.2 > 1: |s| grows by |z| = 1.148 per step
    on the paper's own Example 1 (ship, d = 0.05), with the exact model."""
    gamma, sigma = 0.8, 0.5
    assert not analysis.is_stable(gamma, sigma)
    z = analysis.sliding_poles(gamma, sigma)
    assert z[0] == pytest.approx((-0.8 - math.sqrt(0.64 + 1.6)) / 2, rel=1e-15)
    assert analysis.spectral_radius(gamma, sigma) == pytest.approx((0.8 + math.sqrt(2.24)) / 2, rel=1e-15)
    res = sr.simulate(PLANTS["ShipCourse"][0], ctrl(gamma, sigma), 80, 0.0, [-0.05, 0.0], None, 0.05)
    growth = np.abs(res.s[41:80]) / np.abs(res.s[40:79])
    np.testing.assert_allclose(growth, analysis.spectral_radius(gamma, sigma), rtol=1e-6)
    assert np.all(np.sign(res.s[41:80]) == -np.sign(res.s[40:79]))  # alternating: the dominant root is negative
    assert abs(res.s[79]) > 1e4 * abs(res.s[0])


def test_counterexample_through_sweep():
    sw = sr.sweep(
        PLANTS["ShipCourse"][0],
        ctrl(0.5, 0.5),
        grid={"gamma": [0.5, 0.8], "sigma": [0.5]},
        runs=4,
        steps=500,
        x0=[-0.05, 0.0],
        x0_spread=0.02,
        disturbance=0.05,
    )
    agg = sw.aggregate().set_index("gamma")
    assert agg.loc[0.8, "diverged_fraction"] == 1.0
    assert agg.loc[0.5, "diverged_fraction"] == 0.0
    assert set(sw.results[1].metrics["diverged_reason"]) <= {"|xi| above threshold", "|u| above threshold"}


def test_boundary_distance_against_dense_sampling():
    t = np.linspace(0.0, 1.0, 200001)
    curve_g, curve_s = 1.0 / (1.0 + t), t
    rng = np.random.default_rng(3)
    points = [(0.8, 0.5), (0.5, 0.5), (-0.9, 0.1), (0.95, 0.0), (0.6, 0.95)]
    for gamma, sigma in [*points, *rng.uniform((-0.99, 0), (0.99, 0.99), (20, 2))]:
        brute = np.min(np.hypot(curve_g - gamma, curve_s - sigma))
        assert analysis.boundary_distance(gamma, sigma) == pytest.approx(brute, abs=1e-8)
    assert analysis.boundary_distance(1 / 1.5, 0.5) < 1e-12


# ---------------------------------------------------------------- impulse response and bounds


def closed_form_h(gamma, sigma, n):
    """h(j) = sum_i z1^i z2^(j-i) from the roots of np.roots (independent of the recursion)."""
    z1, z2 = np.roots([1.0, gamma, -gamma * sigma]).astype(complex)
    j = np.arange(n)
    if abs(z1 - z2) < 1e-9:
        return np.real((j + 1) * z1**j)
    return np.real((z1 ** (j + 1) - z2 ** (j + 1)) / (z1 - z2))


@pytest.mark.parametrize("gamma,sigma", [(0.5, 0.5), (0.3, 0.2), (-0.6, 0.8), (-0.5, 0.1), (0.9, 0.1), (-0.95, 0.95)])
def test_impulse_response_and_its_l1_norm_against_brute_force(gamma, sigma):
    h = analysis.impulse_response(gamma, sigma, 6000)
    np.testing.assert_allclose(h[:3], [1.0, -gamma, gamma**2 + gamma * sigma], rtol=1e-15)
    np.testing.assert_allclose(h[:200], closed_form_h(gamma, sigma, 200), atol=1e-12)
    brute = np.sum(np.abs(h))
    norm = analysis.impulse_l1_norm(gamma, sigma)
    assert norm == pytest.approx(brute, rel=1e-10)
    assert norm >= brute * (1 - 1e-14)  # partial sums never exceed it
    assert norm > 1.0 + abs(gamma) - 1e-12  # |h(0)| + |h(1)|: above the paper's 1 whenever gamma != 0
    assert analysis.ultimate_bound(gamma, sigma, 0.02) == pytest.approx(0.02 * norm, rel=1e-15)


def test_l1_norm_known_closed_forms():
    """gamma > 0: h alternates in sign, ||h||_1 = G(-1) = 1 / (1 - gamma (1 + sigma)); gamma < 0 with real
    poles: h > 0, ||h||_1 = G(1) = 1 / (1 + gamma (1 - sigma)); G(x) = 1 / (1 + gamma x - gamma sigma x^2)."""
    for gamma in (0.1, 0.5, 0.9):
        for sigma in (0.0, 0.05, 0.5):
            if gamma * (1 + sigma) < 1:
                assert analysis.impulse_l1_norm(gamma, sigma) == pytest.approx(1 / (1 - gamma * (1 + sigma)), rel=1e-11)
    for gamma, sigma in [(-0.5, 0.1), (-0.8, 0.2), (-0.9, 0.0)]:
        assert analysis.impulse_l1_norm(gamma, sigma) == pytest.approx(1 / (1 + gamma * (1 - sigma)), rel=1e-11)
    assert analysis.impulse_l1_norm(0.5, 0.5) == pytest.approx(4.0, rel=1e-12)
    assert analysis.ultimate_bound(0.5, 0.5, 1e-3) == pytest.approx(4e-3, rel=1e-12)
    assert analysis.impulse_l1_norm(0.0, 0.5) == 1.0 and analysis.ultimate_bound(0.0, 0.3, 0.1) == 0.1
    assert analysis.ultimate_bound(0.8, 0.5, 1e-3) == math.inf and analysis.ultimate_bound(0.8, 0.5, 0.0) == math.inf
    near = 1 / 1.5 * (1 - 1e-4)  # near the boundary the bound blows up like 1 / (1 - gamma (1 + sigma))
    assert analysis.impulse_l1_norm(near, 0.5) == pytest.approx(1e4, rel=1e-9)
    assert analysis.ultimate_bound(0.5, 0.5, 0.0) == 0.0
    assert analysis.paper_bound(1e-3) == 1e-3 and analysis.paper_bound(1e-3, eps=1e-4) == pytest.approx(1.1e-3)


@pytest.mark.parametrize("name", list(PLANTS))
@pytest.mark.parametrize("gamma,sigma", [(0.5, 0.5), (-0.6, 0.8)])
def test_worst_case_disturbance_attains_the_bound_in_simulate(name, gamma, sigma):
    """From s(0) = 0 (reference 0, x0 = 0) the worst-case w, as the plant's physical d, drives |s| at
    the last step to within 1 % of mu ||h||_1 and never above it; the paper's eps + mu is exceeded."""
    plant = PLANTS[name][0]
    mu, steps = 1e-3, 200
    w = analysis.worst_case_disturbance(gamma, sigma, mu, steps)
    assert w.shape == (steps,)
    v = w - sigma * np.concatenate([[0.0], w[:-1]])
    assert np.max(np.abs(v)) <= mu * (1 + 1e-12)
    d = analysis.physical_disturbance(plant, w)
    np.testing.assert_allclose(plant.disturbance_gain * d, w, rtol=1e-15)
    res = sr.simulate(plant, ctrl(gamma, sigma), steps, 0.0, [0.0, 0.0], None, d)
    bound = analysis.ultimate_bound(gamma, sigma, mu)
    assert not res.diverged and res.s[0] == 0.0
    np.testing.assert_allclose(res.s, analysis.sliding_response(gamma, sigma, w)[:steps], rtol=1e-8, atol=1e-14)
    assert abs(res.s[-1]) >= 0.99 * bound
    assert np.max(np.abs(res.s)) <= bound * (1 + 1e-9)
    assert abs(res.s[-1]) > 1.5 * analysis.paper_bound(mu, eps=0.0)  # the paper's bound fails
    if (gamma, sigma) == (0.5, 0.5):
        assert abs(res.s[-1]) == pytest.approx(4 * mu, rel=1e-6)
        # for gamma > 0 the worst case alternates with amplitude mu / (1 + sigma)
        np.testing.assert_allclose(np.abs(w[100:-1]), mu / (1 + sigma), rtol=1e-6)


def test_random_admissible_disturbances_stay_below_the_bound():
    ship = PLANTS["ShipCourse"][0]
    gamma, sigma, mu, steps = 0.5, 0.5, 1e-3, 400
    bound = analysis.ultimate_bound(gamma, sigma, mu)
    rng = np.random.default_rng(11)
    peaks = []
    for trial in range(6):
        v = mu * (rng.uniform(-1, 1, steps) if trial % 2 else rng.choice((-1.0, 1.0), steps))
        w = np.empty(steps)
        prev = 0.0
        for k in range(steps):
            prev = v[k] + sigma * prev
            w[k] = prev
        d = analysis.physical_disturbance(ship, w)
        res = sr.simulate(ship, ctrl(gamma, sigma), steps, 0.0, [0.0, 0.0], None, d)
        peaks.append(np.max(np.abs(res.s)))
        assert peaks[-1] <= bound * (1 + 1e-9)
    assert max(peaks) > mu  # even random sign sequences beat the paper's bound here


def test_sliding_response_reproduces_simulate_with_arbitrary_disturbance():
    rng = np.random.default_rng(5)
    for name, (plant, x0, eta0) in PLANTS.items():
        d = rng.normal(0.0, 1.0, 120) * 1e-3 / abs(plant.disturbance_gain)
        res = sr.simulate(plant, ctrl(0.3, 0.7), 120, 0.0, x0, eta0, d)
        pred = analysis.sliding_response(0.3, 0.7, plant.disturbance_gain * res.d, s0=res.s[0])
        np.testing.assert_allclose(res.s, pred[:120], rtol=1e-9, atol=1e-12, err_msg=name)


# ---------------------------------------------------------------- stability map


@pytest.fixture(scope="module")
def default_map():
    return stability_map.measured_stability()


def test_measured_stability_agrees_with_is_stable_away_from_the_boundary(default_map):
    gammas, sigmas = stability_map.DEFAULT_GAMMAS, stability_map.DEFAULT_SIGMAS
    assert default_map.shape == (39, 20) and default_map.dtype == bool
    predicted = analysis.stability_region(gammas, sigmas)
    far = np.array([[analysis.boundary_distance(g, s) > 0.03 for s in sigmas] for g in gammas])
    assert far.sum() > 700
    mismatch = [
        (g, s)
        for (i, g) in enumerate(gammas)
        for (j, s) in enumerate(sigmas)
        if far[i, j] and default_map[i, j] != predicted[i, j]
    ]
    assert mismatch == []
    # the map contains both kinds, including unstable points inside the paper's (0, 1)^2
    assert (~default_map[far]).sum() == (~predicted[far]).sum() > 50


def test_plot_stability_map_writes_a_png(tmp_path, default_map):
    out = stability_map.plot_stability_map(tmp_path / "map.png")
    path, agreement = out
    assert path == tmp_path / "map.png" and out.agreement == agreement
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    predicted = analysis.stability_region(stability_map.DEFAULT_GAMMAS, stability_map.DEFAULT_SIGMAS)
    assert agreement == int(np.count_nonzero(predicted == default_map))


def test_measured_stability_on_another_plant_and_grid():
    gammas, sigmas = [-0.5, 0.3, 0.7, 0.9], [0.0, 0.6]
    measured = stability_map.measured_stability(
        sr.models.Manipulator(), gammas, sigmas, steps=800, runs=2, x0=[0.1, 0.0], x0_spread=0.05
    )
    np.testing.assert_array_equal(measured, analysis.stability_region(gammas, sigmas))


# ---------------------------------------------------------------- internal dynamics (Theorem 2)


def test_internal_dynamics_bounded_verdicts():
    ib = analysis.internal_dynamics_bounded(sr.models.InternalBenchmark(), 0.2, steps=1000)
    assert ib.bounded and 0 < ib.max_abs_eta < 1.0 and ib.second_half_max <= 1.25 * ib.first_half_max
    assert len(ib.drives) == 7
    nmp = analysis.internal_dynamics_bounded(sr.models.NonMinimumPhase(), 0.2, steps=1000)
    assert not nmp.bounded and nmp.max_abs_eta == math.inf
    # the same plant with a stable zero dynamics (|c| < 1) passes, even around a non-zero reference
    assert analysis.internal_dynamics_bounded(sr.models.NonMinimumPhase(c=0.5), 0.2, steps=1000, reference=0.3).bounded
    ship = analysis.internal_dynamics_bounded(sr.models.ShipCourse(), 0.1, steps=10)
    assert ship.bounded and ship.max_abs_eta == 0.0  # no internal state
    # independent check of the InternalBenchmark verdict: eta1 -> c2 sin(b) / (1 - c1) under constant xi = b
    b = 0.2
    assert ib.drives["constant +bound"][1] == pytest.approx(0.2 * math.sin(b) / 0.5, rel=1e-9)


def test_non_minimum_phase_s_vanishes_while_eta_diverges():
    """Theorem 2 needs Assumption 1: with eta(k+1) = 1.1 eta + 0.5 x1 the law keeps s at 0 (it starts on
    the surface) and tracks y_d = 0.1 exactly, while eta grows like 1.1^k."""
    plant = sr.models.NonMinimumPhase()
    args = dict(reference=0.1, x0=[0.1, 0.1], eta0=[0.0])
    res = sr.simulate(plant, ctrl(0.5, 0.5), 3000, **args)
    assert not res.diverged  # eta stays finite (about 7e123) and the default threshold is inf
    assert np.max(np.abs(res.s[-100:])) < 1e-9 and np.max(np.abs(res.y[-100:] - 0.1)) < 1e-9
    assert abs(res.eta[-1, 0]) > 1e6 and abs(res.eta[-1, 0]) > 1e120
    np.testing.assert_allclose(res.eta[-50:, 0] / res.eta[-51:-1, 0], 1.1, rtol=1e-12)
    # with a threshold the engine stops exactly where |eta| first exceeds it, and says why
    stopped = sr.simulate(plant, ctrl(0.5, 0.5), 3000, divergence_threshold=1e6, **args)
    first = int(np.argmax(np.abs(res.eta[:, 0]) > 1e6))
    assert stopped.diverged and stopped.diverged_at == first and stopped.diverged_reason == "|eta| above threshold"
    # off the surface, s decays to 0 at the predicted rate while eta still diverges
    off = sr.simulate(plant, ctrl(0.5, 0.5), 400, reference=0.1, x0=[0.0, 0.0], eta0=[0.0])
    assert np.max(np.abs(off.s[-50:])) < 1e-12 < abs(off.s[0]) and abs(off.eta[-1, 0]) > 1e6


# ---------------------------------------------------------------- input validation


@pytest.mark.parametrize(
    "call",
    [
        lambda g, s: analysis.characteristic_polynomial(g, s),
        lambda g, s: analysis.sliding_poles(g, s),
        lambda g, s: analysis.spectral_radius(g, s),
        lambda g, s: analysis.is_stable(g, s),
        lambda g, s: analysis.stability_region([g], [s]),
        lambda g, s: analysis.boundary_distance(g, s),
        lambda g, s: analysis.impulse_response(g, s, 5),
        lambda g, s: analysis.impulse_l1_norm(g, s),
        lambda g, s: analysis.ultimate_bound(g, s, 1.0),
        lambda g, s: analysis.sliding_response(g, s, [0.0]),
        lambda g, s: analysis.worst_case_disturbance(g, s, 1.0, 5),
        lambda g, s: stability_map.measured_stability(None, [g], [s], steps=10),
    ],
)
def test_gamma_and_sigma_ranges_are_enforced(call):
    for bad in (1.0, -1.0, 1.5):
        with pytest.raises(ValueError, match=r"gamma must be in the open interval \(-1, 1\), got"):
            call(bad, 0.5)
    for bad in (1.0, -0.1):
        with pytest.raises(ValueError, match=r"sigma must be in the interval \[0, 1\), got"):
            call(0.5, bad)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match=r"gamma must be a finite number"):
            call(bad, 0.5)
        with pytest.raises(ValueError, match=r"sigma must be a finite number"):
            call(0.5, bad)
    with pytest.raises(TypeError, match="gamma must be a real number"):
        call("0.5", 0.5)
    with pytest.raises(TypeError, match="sigma must be a real number"):
        call(0.5, True)


def test_other_argument_checks():
    with pytest.raises(ValueError, match=r"mu must be a finite number >= 0, got -1"):
        analysis.ultimate_bound(0.5, 0.5, -1.0)
    with pytest.raises(ValueError, match=r"mu must be a finite number"):
        analysis.ultimate_bound(0.5, 0.5, math.nan)
    with pytest.raises(ValueError, match=r"mu must be a finite number >= 0"):
        analysis.worst_case_disturbance(0.5, 0.5, -1e-3, 10)
    with pytest.raises(ValueError, match=r"mu must be a finite number >= 0"):
        analysis.paper_bound(-1.0)
    with pytest.raises(ValueError, match=r"eps must be a finite number >= 0"):
        analysis.paper_bound(1.0, eps=-0.5)
    with pytest.raises(ValueError, match=r"mu must be a finite number"):
        analysis.paper_bound(math.inf)
    with pytest.raises(ValueError, match=r"steps must be an integer >= 1, got 0"):
        analysis.worst_case_disturbance(0.5, 0.5, 1.0, 0)
    with pytest.raises(TypeError, match=r"steps must be an integer"):
        analysis.worst_case_disturbance(0.5, 0.5, 1.0, 2.5)
    with pytest.raises(ValueError, match=r"n must be an integer >= 1, got 0"):
        analysis.impulse_response(0.5, 0.5, 0)
    with pytest.raises(sr.ParameterError, match=r"rtol must be a finite number > 0, got 0.0"):
        analysis.impulse_l1_norm(0.5, 0.5, rtol=0.0)
    with pytest.raises(sr.ParameterError, match=r"w\[1\] must be a finite number, got nan"):
        analysis.sliding_response(0.5, 0.5, [0.0, math.nan])
    with pytest.raises(sr.ParameterError, match=r"w must be a 1-D sequence"):
        analysis.sliding_response(0.5, 0.5, [[0.0]])
    with pytest.raises(ValueError, match=r"s0 must be a finite number"):
        analysis.sliding_response(0.5, 0.5, [0.0], s0=math.inf)
    with pytest.raises(ValueError, match=r"sigmas must be a non-empty 1-D sequence"):
        analysis.stability_region([0.1], [])
    with pytest.raises(ValueError, match=r"sigma must be in the interval \[0, 1\)"):
        analysis.stability_boundary([0.2, 1.0])
    no_channel = sr.models.PythonPlant(1, 0, f=lambda xi, eta, p: xi[0], g=lambda xi, eta, p: 1.0, dgain=0.0)
    with pytest.raises(sr.ParameterError, match=r"plant.disturbance_gain must be finite and non-zero, got 0.0"):
        analysis.physical_disturbance(no_channel, [1.0])
    with pytest.raises(sr.ArgumentTypeError, match=r"plant must be an smpc_rs.models plant, got SimpleNamespace"):
        analysis.physical_disturbance(types.SimpleNamespace(disturbance_gain=1.0), [1.0])
    plant = sr.models.InternalBenchmark()
    with pytest.raises(ValueError, match=r"xi_bound must be a finite number >= 0"):
        analysis.internal_dynamics_bounded(plant, -0.1)
    with pytest.raises(ValueError, match=r"xi_bound must be a finite number"):
        analysis.internal_dynamics_bounded(plant, math.nan)
    with pytest.raises(ValueError, match=r"steps must be an integer >= 2, got 1"):
        analysis.internal_dynamics_bounded(plant, 0.1, steps=1)
    with pytest.raises(ValueError, match=r"eta0 must hold 2 finite values"):
        analysis.internal_dynamics_bounded(plant, 0.1, eta0=[0.0])
    with pytest.raises(sr.ParameterError, match=r"growth_tol must be a finite number >= 1, got 0.5"):
        analysis.internal_dynamics_bounded(plant, 0.1, growth_tol=0.5)
    with pytest.raises(ValueError, match=r"steps must be an integer >= 4"):
        stability_map.measured_stability(steps=2)
    with pytest.raises(sr.ArgumentTypeError, match=r"measured_stability sets model itself"):
        stability_map.measured_stability(model=sr.models.ShipCourse())
