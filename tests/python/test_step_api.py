"""The step API: ``controller.bind(model)`` is the engine's law, one sample at a time.

Fed the states ``simulate`` recorded, a bound law returns ``simulate``'s inputs and
sliding variables bit for bit, on every plant kind and every controller; a batched law
is lane for lane the single law; checkpoints (state, pickle, deepcopy) continue the
sequence exactly; every bad input raises a clear error and leaves the law as it was.
"""

import copy
import math
import pickle
import re

import numpy as np
import pytest
from ticker import longest_pause

import smpc_rs as sr

STEPS = 250
SHIP_EQ = dict(
    f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
    g="ts^2*K/T",
    dgain="-ts^2*K/T",
    params={"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0},
)


def python_ship():
    """The ship as Python callables (same operations as the Expression plant)."""
    return sr.models.PythonPlant(
        2,
        0,
        f=lambda x, eta, p: (
            (p["ts"] / p["T"] - 1) * x[0]
            + (2 - p["ts"] / p["T"]) * x[1]
            - p["alpha"] / (p["T"] * p["ts"]) * (x[1] - x[0]) ** 3
        ),
        g=lambda x, eta, p: p["ts"] ** 2 * p["K"] / p["T"],
        dgain=lambda p: -(p["ts"] ** 2) * p["K"] / p["T"],
        params=dict(SHIP_EQ["params"]),
    )


# name: (plant, x0, eta0, model parameter changes for the mismatch case)
PLANTS = {
    "ship": (sr.models.ShipCourse(), [-0.05, 0.0], None, {"K": 0.07, "T": 100.0}),
    "manipulator": (sr.models.Manipulator(), [0.3, 0.31], None, {"m": 1.05, "b": 0.45}),
    "internal": (sr.models.InternalBenchmark(), [0.2, -0.1], [0.3, -0.2], {"b0": 1.3, "a1": 0.4}),
    "non_minimum_phase": (sr.models.NonMinimumPhase(c=0.9), [0.1, 0.0], [0.2], {"a": 0.35}),
    "expression": (sr.models.Expression(2, 0, **SHIP_EQ), [-0.05, 0.0], None, {"K": 0.07}),
    "python": (python_ship(), [-0.05, 0.0], None, {"K": 0.07}),
}


def controllers(plant, x0, eta0):
    """SMPC exact (14), weighted and bounded (13); the two baselines (bounded)."""
    g = plant.drift_gain(x0, eta0 or [])[1]
    free = sr.simulate(plant, sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3), STEPS, 0.05, x0, eta0)
    limit = 0.5 * float(np.max(np.abs(free.u)))
    ts = plant.params.get("ts", 0.1)
    return {
        "smpc": sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3),
        "smpc_weighted_bounded": sr.SMPC(
            lam=[-0.6], gamma=-0.4, sigma=0.3, weight=0.3 * g * g, u_min=-limit, u_max=limit
        ),
        "reaching": sr.ReachingLawSMC(lam=[-0.6], q=1.0, eps=0.01, ts=ts, u_min=-limit, u_max=limit),
        "boundary": sr.BoundaryLayerSMC(lam=[-0.6], q=1.0, eps=0.01, ts=ts, phi=0.02),
    }


def reference(r):
    k = np.arange(STEPS + r)
    return 0.1 * np.sin(2 * np.pi * k / 80.0) + 0.02


def replay(law, res, yd):
    """Steps ``law`` through ``res``'s recorded states; returns u, s, s_bar per step."""
    r = law.r
    out = np.empty((res.steps, 3))
    for k in range(res.steps):
        u = law.step(res.x[k], res.eta[k], reference=yd[k : k + r + 1])
        last = law.last
        assert last["u"] == u
        out[k] = u, last["s"], last["s_bar"]
    return out


@pytest.mark.parametrize("mismatch", [False, True], ids=["exact", "mismatch"])
@pytest.mark.parametrize("name", PLANTS)
def test_bound_law_is_the_simulated_law_bit_for_bit(name, mismatch):
    plant, x0, eta0, changes = PLANTS[name]
    model = plant.with_params(**changes) if mismatch else plant
    yd = reference(plant.r)
    d = 0.05 + 0.02 * np.cos(0.37 * np.arange(STEPS))
    for cname, ctrl in controllers(plant, x0, eta0).items():
        res = sr.simulate(plant, ctrl, STEPS, yd, x0, eta0, d, model=model)
        assert not res.diverged, (name, cname)
        got = replay(ctrl.bind(model), res, yd)
        np.testing.assert_array_equal(got[:, 0], res.u, err_msg=f"{name} {cname} u")
        np.testing.assert_array_equal(got[:, 1], res.s, err_msg=f"{name} {cname} s")
        np.testing.assert_array_equal(got[:, 2], res.s_bar, err_msg=f"{name} {cname} s_bar")


def test_longer_previews_and_constant_references_mean_the_same():
    ship = sr.models.ShipCourse()
    a, b, c = (sr.SMPC(lam=[-0.5]).bind(ship) for _ in range(3))
    for k in range(20):
        xi = (0.01 * k, 0.011 * k)
        ua = a.step(xi, reference=0.1)
        ub = b.step(xi, reference=[0.1, 0.1, 0.1, 99.0, 99.0])
        uc = c.step(np.array(xi), (), np.full(3, 0.1))
        assert ua == ub == uc
    assert a.k == 20 and a.last["s_bar"] != 0.0


@pytest.mark.parametrize(
    "limits",
    [{}, {"du_max": 0.05, "u_prev0": 0.1}, {"du_max": 0.05, "horizon": 4}],
    ids=["box", "box_and_rate", "horizon"],
)
def test_batch_lanes_are_single_laws(limits):
    rng = np.random.default_rng(3)
    plant = sr.models.InternalBenchmark()
    rate = limits
    ctrl = sr.SMPC(lam=[-0.6], gamma=0.4, sigma=0.3, weight=0.01, u_min=-2.0, u_max=2.0, **rate)
    n = 19  # two groups of 8 lanes and three single lanes
    batch = ctrl.bind(plant, batch=n)
    singles = [ctrl.bind(plant) for _ in range(n)]
    assert batch.batch == n and batch.r == 2 and batch.eta_dim == 2
    for k in range(30):
        xi = rng.normal(0, 0.3, (n, 2))
        eta = rng.normal(0, 0.3, (n, 2))
        ref = rng.normal(0, 0.1, (n, 4)) if k % 2 else 0.05 * k
        u = batch.step(xi, eta, ref)
        assert u.shape == (n,) and u.dtype == np.float64
        for i, law in enumerate(singles):
            want = law.step(xi[i], eta[i], ref[i] if k % 2 else ref)
            assert u[i] == want
            assert batch.last["s"][i] == law.last["s"] and batch.last["s_bar"][i] == law.last["s_bar"]
    # A shared preview for every lane; a non-contiguous and an integer array are accepted.
    shared = np.array([0.1, 0.2, 0.3])
    xi = np.asfortranarray(rng.normal(0, 0.3, (n, 2)))
    eta = np.zeros((n, 2), dtype=np.int64)
    u = batch.step(xi, eta, shared)
    for i, law in enumerate(singles):
        assert u[i] == law.step(xi[i], [0.0, 0.0], shared)


def run(law, states, refs):
    return [law.step(x, reference=r) for x, r in zip(states, refs)]


@pytest.mark.parametrize(
    "rate", [{}, {"du_max": 0.01}, {"du_max": 0.01, "horizon": 3}], ids=["box", "box_and_rate", "horizon"]
)
@pytest.mark.parametrize("batch", [None, 3, 11])
def test_checkpoints_continue_exactly(batch, rate):
    ship = sr.models.ShipCourse()
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, u_min=-0.6, u_max=0.6, **rate)
    rng = np.random.default_rng(0)
    shape = (2,) if batch is None else (batch, 2)
    states = [rng.normal(0, 0.05, shape) for _ in range(40)]
    refs = [0.01 * k for k in range(40)]
    straight = ctrl.bind(ship, batch=batch)
    want = run(straight, states, refs)

    law = ctrl.bind(ship, batch=batch)
    run(law, states[:15], refs[:15])
    saved = law.state
    pickled = pickle.loads(pickle.dumps(law))
    copied = copy.deepcopy(law)
    resumed = ctrl.bind(ship, batch=batch)
    resumed.set_state(saved)
    for other in (law, pickled, copied, resumed):
        assert other.k == 15
        got = run(other, states[15:], refs[15:])
        np.testing.assert_array_equal(np.array(got), np.array(want[15:]))
    assert type(pickled) is type(law) and pickled.controller.params == ctrl.params

    law.reset()
    assert law.k == 0 and law.last is None
    np.testing.assert_array_equal(np.array(run(law, states, refs)), np.array(want))


def test_a_fresh_law_is_the_state_at_zero():
    law = sr.SMPC(lam=[-0.5]).bind(sr.models.ShipCourse())
    assert law.k == 0 and law.last is None
    law_id = {"kind": "SmpcPaper", "r": 2, "eta_dim": 0, "memory_len": 0}
    assert law.state == {"law": law_id, "k": 0, "memory": [[]], "last": []}
    law.step((0.1, 0.1))
    # s_bar(0) = 0; the memory then holds the prediction s_m(1) of eq. (7).
    assert law.last["s_bar"] == 0.0 and len(law.state["memory"][0]) == 1


def test_physical_coordinates_are_the_forward_differences():
    ship = sr.models.ShipCourse(ts=0.5)
    assert ship.xi_from_heading(0.2, 0.01) == [0.2, 0.2 + 0.5 * 0.01]
    arm = sr.models.Manipulator(ts=0.01)
    assert arm.xi_from_angle(1.0, -2.0) == [1.0, 1.0 - 0.02]
    # The ship at a steady turn: psi(k+1) of (26) is psi + ts r to first order.
    res = sr.simulate(ship, sr.SMPC(lam=[-0.5]), 3, 0.0, ship.xi_from_heading(0.0, 0.0))
    assert res.x[0].tolist() == [0.0, 0.0]


def unchanged_after(law, bad):
    """``bad(law)`` raises; the law then goes on exactly like one that never saw it."""
    twin = copy.deepcopy(law)
    before = law.state
    with pytest.raises((ValueError, TypeError)) as info:
        bad(law)
    assert law.state == before
    assert law.step((0.02, 0.03), reference=0.1) == twin.step((0.02, 0.03), reference=0.1)
    return str(info.value)


def test_bad_samples_raise_and_change_nothing():
    ship = sr.models.ShipCourse()
    law = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5).bind(ship)
    law.step((0.01, 0.01), reference=0.1)
    cases = [
        (lambda l: l.step((0.1,)), r"xi has length 1, but the law has 1 lane\(s\) of 2 states"),
        (
            lambda l: l.step((0.1, 0.1), eta=[1.0]),
            r"eta has length 1, but the law has 1 lane\(s\) of 0 internal states",
        ),
        (
            lambda l: l.step((0.1, 0.1), reference=[0.1, 0.1]),
            r"reference has length 2, but the law needs the preview y_d\(k\) .. y_d\(k \+ r\), r \+ 1 = 3 samples",
        ),
        (lambda l: l.step((math.nan, 0.1)), r"xi must be finite, but entry 0 is NaN"),
        (lambda l: l.step((0.1, math.inf)), r"xi must be finite, but entry 1 is inf"),
        (lambda l: l.step((0.1, 0.1), reference=math.nan), r"reference must be a finite number, got NaN"),
        (lambda l: l.step((0.1, 0.1), reference=[0.1, math.nan, 0.1]), r"reference must be finite, but entry 1 is NaN"),
        (lambda l: l.step(("a", 0.1)), r"xi must be a 1-D sequence of floats, got a tuple holding str"),
        (lambda l: l.step([True, 0.1]), r"xi must be a 1-D sequence of floats, got a list holding bool"),
        (lambda l: l.step("ab"), r"xi must be a 1-D sequence of floats, got str"),
        (lambda l: l.step(np.array(["0.1", "0"])), r"xi must be a 1-D sequence of floats, got an array of dtype <U3"),
        (
            lambda l: l.step(np.array([0.1j, 0])),
            r"xi must be a 1-D sequence of floats, got an array of dtype complex128",
        ),
        (lambda l: l.step(np.zeros((2, 2))), r"xi must be a 1-D sequence of floats, got an array of shape \(2, 2\)"),
    ]
    for bad, message in cases:
        assert re.search(message, unchanged_after(law, bad)), message


def test_zero_or_non_finite_model_gain_names_g_and_the_state():
    # g = x1 vanishes at x1 = 0.
    plant = sr.models.Expression(2, 0, f="x2", g="x1")
    law = sr.SMPC(lam=[-0.5]).bind(plant)
    message = unchanged_after(law, lambda l: l.step((0.0, 0.5)))
    assert "the model's input gain g = 0 at xi = [0.0, 0.5], eta = [] is zero or not finite" in message
    # An overflowing drift gives a non-finite input.
    huge = sr.models.Expression(2, 0, f="x2^9", g="1")
    law = sr.SMPC(lam=[-0.5]).bind(huge)
    message = unchanged_after(law, lambda l: l.step((0.02, 1e40)))
    assert "the law's input u = " in message and "is not finite" in message


def test_batch_errors_name_the_lane_and_change_no_lane():
    plant = sr.models.Expression(2, 0, f="x2", g="x1")
    batch = sr.SMPC(lam=[-0.5]).bind(plant, batch=3)
    good = np.array([[0.1, 0.2], [0.3, 0.1], [0.2, 0.2]])
    batch.step(good)
    before, bad = batch.state, good.copy()
    bad[1, 0] = 0.0
    with pytest.raises(ValueError, match=r"g = 0 at lane 1 \(xi = \[0.0, 0.1\]"):
        batch.step(bad)
    assert batch.state == before
    with pytest.raises(
        sr.ParameterError,
        match=r"xi must be an array of shape \(3, 2\) \(lanes, components\), got an array of shape \(2, 2\)",
    ):
        batch.step(good[:2])
    with pytest.raises(sr.ParameterError, match=r"reference must be a float, one preview y_d\(k\) .. y_d\(k \+ r\)"):
        batch.step(good, reference=np.zeros((2, 3)))
    with pytest.raises(sr.ParameterError, match=r"eta has length 0, but the law has 2 lane\(s\) of 2 internal states"):
        sr.SMPC(lam=[-0.5]).bind(sr.models.InternalBenchmark(), batch=2).step(np.zeros((2, 2)))
    assert batch.state == before


def test_bind_arguments_are_checked():
    ctrl = sr.SMPC(lam=[-0.5])
    with pytest.raises(TypeError, match="model must be an smpc_rs.models plant, got str"):
        ctrl.bind("ship")
    with pytest.raises(
        ValueError, match=r"lam has length 1, but the model has relative degree r = 3, so lam needs r - 1 = 2 entries"
    ):
        ctrl.bind(sr.models.Expression(3, 0, f="x3", g="1"))
    for batch in (0, -1, 2**64):
        with pytest.raises(sr.ParameterError, match="batch must be an integer >= 1 or None"):
            ctrl.bind(sr.models.ShipCourse(), batch=batch)
    for batch, kind in ((True, "bool"), (2.0, "float"), ("2", "str")):
        with pytest.raises(sr.ArgumentTypeError, match=f"batch must be an integer >= 1 or None, got {kind}"):
            ctrl.bind(sr.models.ShipCourse(), batch=batch)
    assert ctrl.bind(sr.models.ShipCourse(), batch=np.int64(3)).batch == 3
    law = ctrl.bind(sr.models.ShipCourse())
    with pytest.raises(ValueError, match="state memory does not hold this controller's memory"):
        law.set_state({"k": 3, "memory": [[1.0, 2.0]], "last": []})
    with pytest.raises(sr.ParameterError, match=r"state must be a dict with keys 'law', 'k', 'memory', 'last'"):
        law.set_state({"k": 3})
    assert repr(law).startswith("BoundLaw(SMPC(lam=[-0.5], gamma=0.5") and repr(law).endswith("k=0)")


def test_python_plant_exceptions_reach_the_caller():
    def f(x, eta, p):
        if x[0] > 1.0:
            raise RuntimeError("sensor model failed")
        return x[1]

    plant = sr.models.PythonPlant(2, 0, f=f, g=lambda x, eta, p: 1.0)
    law = sr.SMPC(lam=[-0.5]).bind(plant)
    law.step((0.1, 0.1))
    before = law.state
    with pytest.raises(RuntimeError, match="sensor model failed"):
        law.step((2.0, 0.1))
    assert law.state == before
    assert math.isfinite(law.step((0.1, 0.2)))


def test_a_long_batch_step_lets_other_threads_run():
    # 96 cold plans of N = 64 (milliseconds each): the GIL is released for the step, so a
    # thread ticking every millisecond keeps running (with the GIL held it stalled for the
    # whole step: 4.4 s and 49 s in issue #25).
    ctrl = sr.SMPC(lam=[-0.9], horizon=64, u_min=-0.6, u_max=0.6, du_max=0.04)
    law = ctrl.bind(sr.models.ShipCourse(), batch=96)
    u, took, pause = longest_pause(lambda: law.step(np.zeros((96, 2)), reference=0.2))
    # every lane the same cold plan, up the rate limit from u(-1) = 0
    assert np.all(u == u[0]) and 0.0 < u[0] <= 0.04
    assert took > 0.02 and pause < 0.5 * took, (took, pause)


def test_a_long_batch_step_of_a_python_model_is_its_expression_twins():
    # A step long enough to release the GIL (N = 40, 1,600 lane-steps of work per lane):
    # the PythonPlant's callables take it back for each call; the inputs are the
    # Expression twin's bit for bit, and an exception of a callable reaches the caller
    # and leaves the law unchanged.
    def raising(x, eta, p):
        if x[0] > 1.0:
            raise RuntimeError("sensor model failed")
        return x[1]

    ctrl = sr.SMPC(lam=[-0.9], horizon=40, u_min=-0.6, u_max=0.6, du_max=0.04)
    twin = ctrl.bind(sr.models.Expression(2, 0, **SHIP_EQ), batch=3)
    law = ctrl.bind(python_ship(), batch=3)
    rng = np.random.default_rng(5)
    for _ in range(4):
        xi = rng.normal(0, 0.1, (3, 2))
        np.testing.assert_array_equal(law.step(xi, reference=0.2), twin.step(xi, reference=0.2))
    failing = ctrl.bind(sr.models.PythonPlant(2, 0, f=raising, g=lambda x, eta, p: 1.0), batch=3)
    failing.step(np.zeros((3, 2)))
    before = failing.state
    with pytest.raises(RuntimeError, match="sensor model failed"):
        failing.step(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]]))
    assert failing.state == before
