"""Rate limits ``du_min <= u(k) - u(k-1) <= du_max`` on SMPC and the reaching-law baselines.

For the one-step law the cost (12) is a parabola in ``u(k)``, so the limited law is the
clip of (13) to ``[max(u_min, u(k-1) + du_min), min(u_max, u(k-1) + du_max)]``: checked
against a brute-force minimisation, against the oracle over whole runs, and in every
entry point (simulate, monte_carlo, sweep, the step API, the TOML sweep), where the
limits are never violated.
"""

import copy
import math
import pickle

import numpy as np
import pytest
from oracle import oracle_for, smpc_run

import smpc_rs as sr
from smpc_rs.apps.config import load_sweep

SHIP = sr.models.ShipCourse()
G = SHIP.drift_gain([0.0, 0.0], [])[1]


def slack(u):
    """What rounding can add to a rate computed as a difference of inputs: ``u(k-1) + du_max``
    is rounded once, to a few ulps of ``u``."""
    return 4 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(u))))


def one_step_problem(xi, yd, lam, gamma):
    """``(h, g)`` of (9), (12) at ``k = 0`` (``s_bar(0) = 0``), from the oracle ship."""
    ship = oracle_for(SHIP)
    xt = [xi[0] - yd, xi[1] - yd]
    s = lam * xt[0] + xt[1]
    h = lam * xt[1] - yd + ship.f(xi, []) + gamma * s
    return h, ship.g(xi, [])


def test_one_step_clip_is_the_brute_force_minimiser():
    rng = np.random.default_rng(7)
    active = {"rate": 0, "box": 0, "interior": 0}
    for _ in range(300):
        # The ship's g is 5e-5: states of 1e-6 .. 1e-3 rad put (13) inside and outside the limits.
        scale = 10 ** rng.uniform(-7, -3.5)
        xi, yd = rng.normal(0.0, scale, 2), float(rng.normal(0.0, scale))
        weight = float(rng.choice([0.0, rng.uniform(0.0, 3.0)])) * G * G
        u_min, u_max = -float(rng.uniform(0.05, 1.0)), float(rng.uniform(0.05, 1.0))
        du_max = float(rng.uniform(0.001, 0.4))
        du_min = None if rng.uniform() < 0.5 else -float(rng.uniform(0.001, 0.4))
        u_prev0 = float(rng.uniform(u_min, u_max))
        ctrl = sr.SMPC(
            lam=[-0.5],
            gamma=0.3,
            weight=weight,
            u_min=u_min,
            u_max=u_max,
            du_max=du_max,
            du_min=du_min,
            u_prev0=u_prev0,
        )
        u = ctrl.bind(SHIP).step(xi, reference=yd)
        h, g = one_step_problem(xi, yd, -0.5, 0.3)
        lo = max(u_min, u_prev0 + (-du_max if du_min is None else du_min))
        hi = min(u_max, u_prev0 + du_max)
        grid = np.linspace(lo, hi, 200_001)
        cost = (h + g * grid) ** 2 + weight * grid**2
        best = grid[np.argmin(cost)]
        assert lo <= u <= hi
        assert (h + g * u) ** 2 + weight * u * u <= cost.min() * (1 + 1e-12) + 1e-300
        assert abs(u - best) <= (hi - lo) / 200_000 + 1e-15
        unconstrained = -h * g / (g * g + weight)
        if lo < unconstrained < hi:
            active["interior"] += 1
        elif u in (u_min, u_max):
            active["box"] += 1
        else:
            active["rate"] += 1
    assert min(active.values()) >= 20, active


def test_reaching_law_clip_is_the_brute_force_minimiser():
    """The baselines with limits: the input nearest the reaching target, ``(s(k+1) - target)^2``."""
    rng = np.random.default_rng(8)
    ship = oracle_for(SHIP)
    for _ in range(100):
        xi, yd = rng.normal(0.0, 0.05, 2), float(rng.normal(0.0, 0.05))
        du_max, u_prev0 = float(rng.uniform(0.001, 0.4)), float(rng.uniform(-0.5, 0.5))
        ctrl = sr.BoundaryLayerSMC(
            lam=[-0.5], q=2.0, eps=0.01, ts=0.1, phi=0.02, u_min=-0.6, u_max=0.6, du_max=du_max, u_prev0=u_prev0
        )
        u = ctrl.bind(SHIP).step(xi, reference=yd)
        xt = [xi[0] - yd, xi[1] - yd]
        s = -0.5 * xt[0] + xt[1]
        target = (1 - 0.2) * s - 0.01 * 0.1 * min(1.0, max(-1.0, s / 0.02))
        known = -0.5 * xt[1] - yd + ship.f(xi, [])
        lo, hi = max(-0.6, u_prev0 - du_max), min(0.6, u_prev0 + du_max)
        grid = np.linspace(lo, hi, 200_001)
        cost = (known + ship.g(xi, []) * grid - target) ** 2
        assert lo <= u <= hi
        assert abs(u - grid[np.argmin(cost)]) <= (hi - lo) / 200_000 + 1e-15


PLANTS = {
    "ship": (sr.models.ShipCourse(), [-0.05, 0.0], None, {"K": 0.07, "T": 100.0}),
    "manipulator": (sr.models.Manipulator(), [0.3, 0.31], None, {"m": 1.05, "b": 0.45}),
    "internal": (sr.models.InternalBenchmark(), [0.2, -0.1], [0.3, -0.2], {"b0": 1.3, "a1": 0.4}),
}


@pytest.mark.parametrize("mismatch", [False, True])
@pytest.mark.parametrize("name", PLANTS)
def test_rate_limited_simulate_matches_the_oracle(name, mismatch):
    plant, x0, eta0, changes = PLANTS[name]
    model = plant.with_params(**changes) if mismatch else plant
    steps = 300
    yd = 0.1 * np.sin(0.05 * np.arange(steps + plant.r)) + 0.02
    d = 0.05 + 0.02 * np.cos(0.37 * np.arange(steps))
    free = sr.simulate(plant, sr.SMPC(lam=[-0.6], gamma=-0.4, sigma=0.3), steps, yd, x0, eta0, d, model)
    du_max = 0.05 * float(np.max(np.abs(np.diff(free.u))))
    rate_only = sr.SMPC(lam=[-0.6], gamma=-0.4, sigma=0.3, du_max=du_max, du_min=-0.5 * du_max)
    u_max = 0.7 * float(np.max(sr.simulate(plant, rate_only, steps, yd, x0, eta0, d, model).u))
    limits = dict(du_max=du_max, du_min=-0.5 * du_max, u_prev0=0.3 * u_max)
    ctrl = sr.SMPC(lam=[-0.6], gamma=-0.4, sigma=0.3, u_max=u_max, **limits)
    res = sr.simulate(plant, ctrl, steps, yd, x0, eta0, d, model)
    want = smpc_run(
        oracle_for(plant), oracle_for(model), [-0.6], -0.4, 0.3, 0.0, None, u_max, steps, yd, d, x0,
        eta0 or [0.0] * plant.eta_dim, **limits,
    )  # fmt: skip
    assert not res.diverged
    for key in ("u", "s", "s_bar", "x"):
        scale = float(np.max(np.abs(want[key])))
        np.testing.assert_allclose(getattr(res, key), want[key], rtol=1e-9, atol=1e-12 * scale, err_msg=key)
    du = np.diff(np.r_[limits["u_prev0"], res.u])
    assert np.all(du <= du_max + slack(res.u)) and np.all(du >= -0.5 * du_max - slack(res.u))
    assert np.all(res.u <= u_max)
    rate_active = np.isclose(du, du_max, rtol=1e-9) | np.isclose(du, -0.5 * du_max, rtol=1e-9)
    assert rate_active.sum() >= 5 and (res.u == u_max).sum() >= 1, "limits never active: test would be vacuous"


def test_limits_are_never_violated_in_monte_carlo():
    """Gaussian disturbance, +-20 % K and T: every run of every batch keeps box and rate."""
    du_max, u_max = 0.01, 0.3
    ctrl = sr.SMPC(lam=[-0.5], gamma=-0.5, sigma=0.5, u_min=-u_max, u_max=u_max, du_max=du_max)
    runs, steps = 70, 1500
    mc = sr.monte_carlo(
        SHIP,
        ctrl,
        steps,
        runs,
        reference=0.1,
        x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.05),
        uncertainty={"K": 0.2, "T": 0.2},
        record=list(range(runs)),
        threads=2,
    )
    assert not mc.metrics["diverged"].any()
    at_rate = 0
    for run in range(runs):
        u = mc.trajectories[run].u
        du = np.diff(np.r_[0.0, u])
        assert np.all(np.abs(du) <= du_max + slack(u)) and np.all(np.abs(u) <= u_max)
        at_rate += int(np.sum(np.isclose(np.abs(du), du_max, rtol=1e-9)))
    assert at_rate > runs * 10, "the rate limit was never active"
    # The per-run law is the simulated one: run 5 replayed by simulate, bit for bit.
    k_t = {"K": mc.params["K"][5], "T": mc.params["T"][5]}
    again = sr.monte_carlo(
        SHIP, ctrl, steps, 1, first_run=5, reference=0.1, x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.05), uncertainty={"K": 0.2, "T": 0.2}, record=[5], threads=1,
    )  # fmt: skip
    np.testing.assert_array_equal(again.trajectories[5].u, mc.trajectories[5].u)
    assert again.params["K"][0] == k_t["K"]


def test_previous_input_outside_a_changed_box_moves_back_at_the_full_rate():
    """No infeasibility: u(k-1) above the box is brought in at du_min per step, then the law resumes."""
    ctrl = sr.SMPC(lam=[-0.5], gamma=-0.5, sigma=0.5, u_min=-0.2, u_max=0.2, du_max=0.05, u_prev0=0.5)
    res = sr.simulate(SHIP, ctrl, 200, reference=0.0, x0=[0.0, 0.0])
    np.testing.assert_allclose(res.u[:6], [0.45, 0.4, 0.35, 0.3, 0.25, 0.2], rtol=0, atol=1e-15)
    assert np.all(np.abs(res.u[6:]) <= 0.2)
    # The same through the step API, from a u(k-1) outside the box (a checkpoint holds one
    # only between u_prev0 and the box: a u(k-1) the law cannot have reached is refused).
    law = ctrl.bind(SHIP)
    law.step([0.0, 0.0], reference=0.0)
    state = law.state
    state["memory"][0][-1] = 0.48
    law.set_state(state)
    assert law.step([0.0, 0.0], reference=0.0) == pytest.approx(0.43, abs=1e-15)
    state["memory"][0][-1] = -0.31
    with pytest.raises(sr.ParameterError, match=r"u\(k-1\) must be in \[-0.2, 0.5\]"):
        law.set_state(state)


def test_the_step_api_carries_u_prev_and_checkpoints_continue_exactly():
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6, u_max=0.6, du_max=0.004, u_prev0=0.1)
    law = ctrl.bind(SHIP)
    law_id = {"kind": "SmpcRate", "r": 2, "eta_dim": 0, "memory_len": 1}
    assert law.state == {"law": law_id, "k": 0, "memory": [[0.1]], "last": []}
    rng = np.random.default_rng(3)
    states = [rng.normal(0, 0.05, 2) for _ in range(40)]
    straight = [law.step(x, reference=0.02) for x in states]
    assert np.all(np.abs(np.diff(np.r_[0.1, straight])) <= 0.004 + slack(straight))
    law.reset()
    first = [law.step(x, reference=0.02) for x in states[:15]]
    assert len(law.state["memory"][0]) == 2 and law.state["memory"][0][1] == first[-1]
    copies = [pickle.loads(pickle.dumps(law)), copy.deepcopy(law), ctrl.bind(SHIP)]
    copies[2].set_state(law.state)
    for other in [law, *copies]:
        assert [other.step(x, reference=0.02) for x in states[15:]] == straight[15:]
    with pytest.raises(ValueError, match="state memory does not hold this controller's memory"):
        law.set_state({"k": 3, "memory": [[1.0]], "last": []} | {"memory": [[0.1, 0.2, 0.3]]})
    batch = ctrl.bind(SHIP, batch=3)
    assert batch.state["memory"] == [[0.1]] * 3


def test_baseline_memory_is_empty_without_rate_limits():
    plain = sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1).bind(SHIP)
    limited = sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, du_max=0.01).bind(SHIP)
    plain.step([0.1, 0.1], reference=0.0)
    u = limited.step([0.1, 0.1], reference=0.0)
    assert plain.state["memory"] == [[]] and limited.state["memory"] == [[u]] and abs(u) == pytest.approx(0.01)


RUN = dict(reference=0.1, x0=[-0.05, 0.0], disturbance=sr.disturbance.Gaussian(0.05, 0.02), transient=0)


def test_sweep_over_rate_limits_is_monte_carlo_per_point():
    ctrl = sr.SMPC(lam=[-0.5], gamma=-0.5, sigma=0.5, u_min=-0.6, u_max=0.6)
    sw = sr.sweep(SHIP, ctrl, {"du_max": [0.002, 0.02, None]}, runs=4, steps=800, **RUN)
    tv = []
    for value, point in zip([0.002, 0.02, None], sw.results):
        alone = sr.monte_carlo(SHIP, sr.SMPC(**{**ctrl.params, "du_max": value}), 800, 4, **RUN)
        np.testing.assert_array_equal(point.metrics["rms_du"], alone.metrics["rms_du"])
        tv.append(point.metrics["rms_du"].max())
    assert tv[0] < tv[1], "a tighter rate limit gives smaller input steps"
    assert [p["du_max"] for p in sw.points] == [0.002, 0.02, None]


def test_toml_sweep_takes_rate_limits(tmp_path):
    path = tmp_path / "rate.toml"
    path.write_text(
        """
plant = "ShipCourse"
[controller]
lam = [-0.5]
gamma = -0.5
u_max = 0.6
u_min = -0.6
du_max = 0.01
u_prev0 = 0.05
[study]
steps = 500
runs = 3
x0 = [-0.05, 0.0]
reference = 0.1
[grid]
du_min = [-0.005, -0.02]
"""
    )
    kwargs = load_sweep(path)
    assert kwargs["controller"].du_max == 0.01 and kwargs["controller"].u_prev0 == 0.05
    sw = sr.sweep(**kwargs)
    for du_min, point in zip([-0.005, -0.02], sw.results):
        ctrl = sr.SMPC(lam=[-0.5], gamma=-0.5, u_min=-0.6, u_max=0.6, du_max=0.01, du_min=du_min, u_prev0=0.05)
        alone = sr.monte_carlo(SHIP, ctrl, 500, 3, x0=[-0.05, 0.0], reference=0.1, record=[0])
        np.testing.assert_array_equal(point.metrics["tv_u"], alone.metrics["tv_u"])
        du = np.diff(np.r_[0.05, alone.trajectories[0].u])
        u = alone.trajectories[0].u
        assert du.min() >= du_min - slack(u) and du.max() <= 0.01 + slack(u)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(du_max=0.0), "du_max must be a finite number > 0, got 0"),
        (dict(du_max=-0.1), "du_max must be a finite number > 0"),
        (dict(du_max=math.nan), "du_max must be a finite number > 0, got NaN"),
        (dict(du_max=math.inf), "du_max must be a finite number > 0, got inf"),
        (dict(du_min=0.1), "du_min must be a finite number < 0, got 0.1"),
        (dict(du_max=0.1, du_min=0.0), "du_min must be a finite number < 0"),
        (dict(du_max=0.1, u_prev0=math.nan), "u_prev0 must be a finite number, got NaN"),
    ],
)
def test_rate_limit_validation(kwargs, message):
    for make in (
        lambda: sr.SMPC(lam=[-0.5], **kwargs),
        lambda: sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, **kwargs),
    ):
        with pytest.raises(ValueError, match=message.replace("(", r"\(")):
            make()


def test_only_one_side_limited():
    """``du_min`` alone limits the fall and leaves the rise open (and vice versa with ``du_max``)."""
    res = sr.simulate(SHIP, sr.SMPC(lam=[-0.5], gamma=-0.5, du_min=-0.01), 300, reference=0.05, x0=[0.0, 0.0])
    du = np.diff(np.r_[0.0, res.u])
    assert du.min() >= -0.01 - slack(res.u) and du.max() > 1.0
