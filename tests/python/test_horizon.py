"""The horizon law ``SMPC(..., horizon=N)`` (docs/theory.md, Section 11).

Its plan minimises the N-step cost (12') of the nonlinear model under the box and rate
limits: checked against a brute-force minimisation of the cost computed by the
plain-Python oracle (N = 2) and by sampling feasible plans around it (N = 8). It runs
in every entry point with the same bits, never violates a limit, continues exactly from
checkpoints, and without active limits or weights its first input is law (14).
"""

import copy
import functools
import math
import pickle

import numpy as np
import pytest
from oracle import horizon_cost, oracle_for

import smpc_rs as sr

SHIP = sr.models.ShipCourse(ts=1.0)
RUDDER, RATE = math.radians(35.0), math.radians(2.32)  # rudder stops and rate per 1 s sample
S2 = dict(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-RUDDER, u_max=RUDDER, du_max=RATE)


def slack(u):
    """Rounding in a rate computed as a difference of inputs (a few ulps of u)."""
    return 4 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(u))))


def first_plan(ctrl, model, xi, eta, yd):
    """The plan of the first step, from the law's checkpoint: ``u(0)`` and the shifted rest."""
    law = ctrl.bind(model)
    u = law.step(xi, eta, reference=yd)
    memory = law.state["memory"][0]
    plan = memory[-ctrl.horizon :]
    assert memory[-ctrl.horizon - 1] == u
    return np.r_[u, plan[:-1]]


def feasible(v, u_prev, lo, hi, down, up, tol=1e-12):
    d = np.diff(np.r_[u_prev, v])
    return np.all(v >= lo - tol) and np.all(v <= hi + tol) and np.all(d >= down - tol) and np.all(d <= up + tol)


CASES = {
    # plant, model kwargs, state sampler, box, rate, weights relative to g^2
    "ship": (SHIP, lambda rng: ([rng.normal(0, 0.05)] * 2, []), 0.6, 0.04),
    "manipulator": (
        sr.models.Manipulator(ts=0.05),
        lambda rng: (list(rng.normal(0, 0.5, 1).repeat(2) + [0.0, rng.normal(0, 0.05)]), []),
        3.0,
        0.5,
    ),
    "internal": (
        sr.models.InternalBenchmark(),
        lambda rng: (list(rng.normal(0, 0.3, 2)), list(rng.normal(0, 0.3, 2))),
        0.8,
        0.3,
    ),
}


@pytest.mark.parametrize("name", CASES)
def test_two_step_plan_is_the_brute_force_minimum(name):
    plant, sample, box, rate = CASES[name]
    model = oracle_for(plant)
    rng = np.random.default_rng(5)
    active = 0
    for trial in range(8):
        xi, eta = sample(rng)
        g = model.g(xi, eta)
        yd = [float(rng.normal(0, 0.1))] * (plant.r + 1)
        u_prev = float(rng.uniform(-0.5 * box, 0.5 * box))
        weight, rate_weight = (0.0, 0.0) if trial % 2 == 0 else (0.3 * g * g, 0.5 * g * g)
        ctrl = sr.SMPC(
            lam=[-0.6], gamma=-0.3, sigma=0.4, weight=weight, rate_weight=rate_weight, u_min=-box, u_max=box,
            du_max=rate, u_prev0=u_prev, horizon=2,
        )  # fmt: skip
        v = first_plan(ctrl, plant, xi, eta, yd)
        assert feasible(v, u_prev, -box, box, -rate, rate)

        cost = functools.partial(horizon_cost, model, [-0.6], -0.3, 0.4, weight, rate_weight, xi, eta, yd, 0.0, u_prev)

        # Grid over v0 in its interval and the step v1 - v0 in the rate interval.
        v0 = np.linspace(max(-box, u_prev - rate), min(box, u_prev + rate), 801)
        dv = np.linspace(-rate, rate, 801)
        best, arg = math.inf, None
        for a in v0:
            v1 = np.clip(a + dv, -box, box)
            vals = [cost([a, b]) for b in v1[::8]]
            i = int(np.argmin(vals))
            # refine around the coarse minimum in this row
            lo, hi = max(0, 8 * i - 8), min(len(v1), 8 * i + 9)
            fine = [cost([a, b]) for b in v1[lo:hi]]
            j = int(np.argmin(fine))
            if fine[j] < best:
                best, arg = fine[j], (a, v1[lo + j])
        scale = max(best, 1e-300)
        assert cost(v) <= best + 1e-9 * scale, (cost(v), best)
        spacing = 2 * rate / 800
        assert abs(v[0] - arg[0]) <= 2 * spacing + 1e-12 or cost(v) <= best, (v, arg)
        active += int(not feasible(v, u_prev, -box, box, -rate, rate, tol=-1e-9))
    assert active >= 2, "limits never active at the optimum: test would be vacuous"


@pytest.mark.parametrize("name", CASES)
def test_longer_plans_beat_every_nearby_feasible_plan(name):
    """N = 8: no feasible plan sampled around the law's plan has a lower nonlinear cost."""
    plant, sample, box, rate = CASES[name]
    model = oracle_for(plant)
    rng = np.random.default_rng(6)
    for trial in range(3):
        xi, eta = sample(rng)
        g = model.g(xi, eta)
        yd = [float(rng.normal(0, 0.1))] * (plant.r + 1)
        u_prev = float(rng.uniform(-0.5 * box, 0.5 * box))
        weight, rate_weight = 0.1 * g * g, 0.2 * g * g * (trial % 2)
        ctrl = sr.SMPC(
            lam=[-0.6], gamma=0.2, sigma=0.4, weight=weight, rate_weight=rate_weight, u_min=-box, u_max=box,
            du_max=rate, u_prev0=u_prev, horizon=8,
        )  # fmt: skip
        v = first_plan(ctrl, plant, xi, eta, yd)
        assert feasible(v, u_prev, -box, box, -rate, rate)

        cost = functools.partial(horizon_cost, model, [-0.6], 0.2, 0.4, weight, rate_weight, xi, eta, yd, 0.0, u_prev)

        base = cost(v)
        for size in (1e-4, 1e-3, 1e-2, 0.1):
            for _ in range(150):
                w = v + size * box * rng.normal(size=8)
                prev = u_prev
                for j in range(8):  # the nearest feasible plan, left to right
                    w[j] = min(max(w[j], -box, prev - rate), box, prev + rate)
                    prev = w[j]
                assert cost(w) >= base - 1e-10 * max(base, 1e-300), (size, cost(w), base)


def s2_run(steps=300, **kwargs):
    ctrl = sr.SMPC(**{**S2, **kwargs})
    return ctrl, sr.simulate(SHIP, ctrl, steps, reference=0.2, x0=[0.0, 0.0], disturbance=0.05)


def test_the_horizon_plans_around_the_rate_limit():
    """S2: the one-step law swings past the new course, the horizon law does not."""
    _, one = s2_run(horizon=1)
    _, ten = s2_run(horizon=30)
    for res in (one, ten):
        assert np.all(np.abs(res.u) <= RUDDER) and np.all(np.abs(np.diff(np.r_[0.0, res.u])) <= RATE + slack(res.u))
    assert one.y.max() > 0.3 and ten.y.max() < 0.2 * 1.01
    e = np.abs(ten.y - 0.2)
    assert np.flatnonzero(e >= 0.01)[-1] + 1 <= 80, "settles within 80 s"


def test_without_active_limits_or_weights_the_first_input_is_law_14():
    """Section 11.2: with lambda = rho = 0 and nothing active, every residual can be zeroed."""
    plant = sr.models.ShipCourse()
    base = dict(lam=[-0.5], gamma=-0.5, sigma=0.5)
    one = sr.simulate(plant, sr.SMPC(**base), 400, reference=0.05, x0=[0.0, 0.0], disturbance=0.05)
    many = sr.simulate(plant, sr.SMPC(**base, horizon=6), 400, reference=0.05, x0=[0.0, 0.0], disturbance=0.05)
    np.testing.assert_allclose(many.u, one.u, rtol=1e-7, atol=1e-9 * np.max(np.abs(one.u)))


def test_rate_weight_alone_is_the_closed_form_for_one_step():
    """N = 1 with rho > 0: u = (rho u(k-1) - g h) / (g^2 + lambda + rho), clipped."""
    rng = np.random.default_rng(9)
    ship = oracle_for(SHIP)
    for _ in range(50):
        xi, yd, up = rng.normal(0, 1e-3, 2), float(rng.normal(0, 1e-3)), float(rng.uniform(-0.3, 0.3))
        g = ship.g(xi, [])
        lam_w, rho = float(rng.uniform(0, 2)) * g * g, float(rng.uniform(0.1, 3)) * g * g
        ctrl = sr.SMPC(lam=[-0.9], gamma=0.1, weight=lam_w, rate_weight=rho, u_prev0=up, u_min=-0.5, u_max=0.5)
        u = ctrl.bind(SHIP).step(xi, reference=yd)
        h = -0.9 * (xi[1] - yd) - yd + ship.f(xi, []) + 0.1 * (-0.9 * (xi[0] - yd) + xi[1] - yd)
        grid = np.linspace(-0.5, 0.5, 100_001)
        cost = (h + g * grid) ** 2 + lam_w * grid**2 + rho * (grid - up) ** 2
        assert abs(u - grid[np.argmin(cost)]) <= 1e-5
        want = min(max((rho * up - g * h) / (g * g + lam_w + rho), -0.5), 0.5)
        assert u == pytest.approx(want, rel=1e-12, abs=1e-15)


MC = dict(
    reference=0.2,
    x0=[0.0, 0.0],
    disturbance=sr.disturbance.Gaussian(0.05, 0.02),
    uncertainty={"K": 0.1, "T": 0.1},
)


def test_monte_carlo_is_deterministic_and_never_violates_a_limit():
    ctrl = sr.SMPC(**S2, horizon=12)
    runs, steps = 40, 200
    mc = sr.monte_carlo(SHIP, ctrl, steps, runs, record=list(range(runs)), threads=2, **MC)
    one = sr.monte_carlo(SHIP, ctrl, steps, runs, record=list(range(runs)), threads=1, **MC)
    split = sr.monte_carlo(SHIP, ctrl, steps, 7, first_run=33, record=list(range(33, 40)), threads=2, **MC)
    assert not mc.metrics["diverged"].any()
    for run in range(runs):
        u = mc.trajectories[run].u
        assert np.array_equal(u, one.trajectories[run].u), f"thread count changed run {run}"
        du = np.diff(np.r_[0.0, u])
        assert np.all(np.abs(u) <= RUDDER) and np.all(np.abs(du) <= RATE + slack(u))
    for run in range(33, 40):
        assert np.array_equal(split.trajectories[run].u, mc.trajectories[run].u), f"batch changed run {run}"
    # Run 3 alone, with its drawn plant, is the study's run 3 (a batch of one, other builds).
    plant = SHIP.with_params(K=mc.params["K"][3], T=mc.params["T"][3])
    d = mc.trajectories[3].d
    alone = sr.simulate(plant, ctrl, steps, reference=0.2, x0=[0.0, 0.0], disturbance=d, model=SHIP)
    np.testing.assert_array_equal(alone.u, mc.trajectories[3].u)


def test_uncertain_ship_loses_no_run():
    """S2's study under +-10 % K and T (the issue's target, on 200 runs here)."""
    mc = sr.monte_carlo(SHIP, sr.SMPC(**S2, horizon=30), 400, 200, **{**MC, "disturbance": 0.05})
    assert not mc.metrics["diverged"].any()
    assert np.all(mc.metrics["max_abs_error"] < 0.01), "every run settled within 0.01 rad by step 200"


def test_bound_law_is_simulate_and_checkpoints_continue_exactly():
    ctrl = sr.SMPC(**S2, horizon=10, rate_weight=1e-7)
    res = sr.simulate(SHIP, ctrl, 60, reference=0.2, x0=[0.0, 0.0], disturbance=0.05)
    law = ctrl.bind(SHIP)
    assert law.state["memory"] == [[0.0] * 11], "u(-1) and the constant plan"
    got = [law.step(res.x[k], reference=[0.2] * 3) for k in range(30)]
    np.testing.assert_array_equal(got, res.u[:30])
    saved = law.state
    assert len(saved["memory"][0]) == 12  # s_m, u(k-1), the plan
    copies = [pickle.loads(pickle.dumps(law)), copy.deepcopy(law), ctrl.bind(SHIP)]
    copies[2].set_state(saved)
    for other in [law, *copies]:
        rest = [other.step(res.x[k], reference=[0.2] * 3) for k in range(30, 60)]
        np.testing.assert_array_equal(rest, res.u[30:])
    batch = ctrl.bind(SHIP, batch=3)
    for k in range(20):
        u = batch.step(np.repeat(res.x[k][None], 3, axis=0), reference=[[0.2] * 3])  # one shared preview
        np.testing.assert_array_equal(u, [res.u[k]] * 3)
    with pytest.raises(ValueError, match="state memory does not hold this controller's memory"):
        law.set_state({**saved, "memory": [saved["memory"][0][:-2]]})


def test_previous_input_outside_a_changed_box_is_brought_back_at_the_full_rate():
    ctrl = sr.SMPC(**{**S2, "u_max": 0.3}, horizon=10, u_prev0=0.5)
    res = sr.simulate(SHIP, ctrl, 200, reference=0.2, x0=[0.0, 0.0])
    np.testing.assert_allclose(res.u[:4], 0.5 - RATE * np.arange(1, 5), rtol=0, atol=1e-15)
    assert np.all(res.u[5:] <= 0.3) and np.all(np.abs(np.diff(res.u)) <= RATE + slack(res.u))


def test_sweep_over_the_horizon():
    ctrl = sr.SMPC(**S2)
    sw = sr.sweep(SHIP, ctrl, {"horizon": [1, 5, 30]}, runs=2, steps=150, **{**MC, "transient": 0})
    for n, point in zip([1, 5, 30], sw.results):
        alone = sr.monte_carlo(SHIP, sr.SMPC(**S2, horizon=n), 150, 2, **{**MC, "transient": 0})
        np.testing.assert_array_equal(point.metrics["rms_error"], alone.metrics["rms_error"])
    assert sw.results[2].metrics["rms_error"].max() < sw.results[0].metrics["rms_error"].min()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(horizon=0), "horizon must be an integer in 1 ..= 256, got 0"),
        (dict(horizon=257), "horizon must be an integer in 1 ..= 256, got 257"),
        (dict(horizon=-3), "horizon must be an integer in 1 ..= 256, got -3"),
        (dict(rate_weight=-1.0), "rate_weight must be a finite number >= 0, got -1"),
        (dict(rate_weight=math.nan), "rate_weight must be a finite number >= 0, got NaN"),
    ],
)
def test_horizon_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sr.SMPC(lam=[-0.5], **kwargs)


def test_horizon_must_be_an_integer():
    with pytest.raises(TypeError, match="horizon"):
        sr.SMPC(lam=[-0.5], horizon=2.5)


def test_diverging_lanes_do_not_hang_or_leak_into_others():
    """A run that goes non-finite stops (flagged) and the runs beside it are unchanged."""
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.9, sigma=0.9, u_min=-1e3, u_max=1e3, du_max=1e3, horizon=4)
    ship = sr.models.ShipCourse()
    kwargs = dict(reference=0.0, x0=[0.1, 0.0], uncertainty={"K": sr.uncertainty.Choice([0.063, 1e6])})
    mc = sr.monte_carlo(ship, ctrl, 300, 8, divergence_threshold=1e6, record=list(range(8)), **kwargs)
    assert mc.metrics["diverged"].any() and not mc.metrics["diverged"].all()
    for run in np.flatnonzero(~mc.metrics["diverged"]):
        alone = sr.monte_carlo(ship, ctrl, 300, 1, first_run=int(run), record=[int(run)], **kwargs)
        np.testing.assert_array_equal(alone.trajectories[int(run)].u, mc.trajectories[int(run)].u)
