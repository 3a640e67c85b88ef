"""The step API's checks, one rule each (issue #25): every bad argument of ``BoundLaw`` and
``BatchLaw`` is a ``ParameterError`` (or ``ArgumentTypeError``) naming it; a batch's
reference array is read by one rule that reads no shape two ways; a checkpoint says which
law it belongs to and is refused by any other, and its numbers are checked against the
law's limits."""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
from hostile import counted, examples, names_one_of, pick, seeds
from hypothesis import given, settings

import smpc_rs as sr

SHIP = sr.models.ShipCourse()
INTERNAL = sr.models.InternalBenchmark()


# ---------------------------------------------------------------------------------------
# Bad arguments: the same checks, the same classes, for the single and the batched law


def named(exc: BaseException, names: set[str]) -> bool:
    """``exc`` is a ``ParameterError``/``ArgumentTypeError`` whose ``.name`` is one of
    ``names`` (or an entry of one: ``state["memory"][0]``)."""
    return isinstance(exc, (sr.ParameterError, sr.ArgumentTypeError)) and names_one_of(exc.name, names)


@pytest.mark.parametrize("batch", [None, 3])
def test_every_shape_error_names_its_argument(batch):
    n = batch or 1
    law = sr.SMPC(lam=[-0.5]).bind(INTERNAL, batch=batch)  # r = 2, eta_dim = 2
    good_xi = np.zeros((n, 2)) if batch else np.zeros(2)
    good_eta = np.zeros((n, 2)) if batch else np.zeros(2)
    cases = {
        "xi": [np.zeros((3, 3)), np.zeros((2, 3)), np.zeros(3), np.zeros((n, 2, 1)), np.zeros(5)],
        "eta": [None, np.zeros((n, 1)), np.zeros((n + 1, 2)), np.zeros(7), np.zeros(1)],
        "reference": [np.zeros((1, 2)), np.zeros((1, 3))[:, :2], np.zeros((n + 1, 3)), np.zeros((n, 2)), [0.1, 0.2]],
    }
    for what, values in cases.items():
        for value in values:
            args = {"xi": good_xi, "eta": good_eta, "reference": 0.1}
            args[what] = value
            before = law.state
            with pytest.raises((sr.ParameterError, sr.ArgumentTypeError)) as info:
                law.step(args["xi"], args["eta"], args["reference"])
            assert named(info.value, {what}), (what, value, info.value.name, str(info.value))
            assert law.state == before


@pytest.mark.parametrize("batch", [None, 4])
def test_every_malformed_state_names_its_entry(batch):
    law = sr.SMPC(lam=[-0.5], du_max=0.1).bind(SHIP, batch=batch)
    good = law.state
    cases = [{}, {"k": 0}, {"k": 0, "memory": []}, {"memory": good["memory"], "last": []}]
    cases += [dict(good, k=-1), dict(good, k=2**64), dict(good, memory=[[0.0]] * 99), dict(good, last=[[0.0]] * 4)]
    cases += [dict(good, law=3), dict(good, law={"kind": "SmpcPaper"}), dict(good, law=dict(good["law"], r=-2))]
    for state in cases:
        with pytest.raises((sr.ParameterError, sr.ArgumentTypeError)) as info:
            law.set_state(state)
        assert named(info.value, {"state"}), (state, str(info.value))
        assert law.state == good


# ---------------------------------------------------------------------------------------
# A batch's reference: no shape read two ways


def test_a_per_lane_setpoint_is_not_read_as_one_preview():
    n = 64
    setpoints = np.linspace(-0.2, 0.2, n)
    xi = np.tile([0.05, 0.051], (n, 1))
    batch = sr.SMPC(lam=[-0.5]).bind(SHIP, batch=n)
    with pytest.raises(sr.ParameterError) as info:
        batch.step(xi, reference=setpoints)
    message = str(info.value)
    assert info.value.name == "reference" and batch.k == 0
    assert "one value per lane or one preview of 64 samples? Give (64, 1) or (1, 64)" in message
    # Each lane at its own setpoint: what a single law at that setpoint gives.
    u = batch.step(xi, reference=setpoints[:, None])
    for i in range(n):
        assert u[i] == sr.SMPC(lam=[-0.5]).bind(SHIP).step(xi[i], reference=float(setpoints[i]))


def lane_reference(shape, values, lanes, r):
    """What the rule says lane ``l`` tracks: its preview ``y_d(k) .. y_d(k + r)``, or
    ``None`` if the shape must be refused; written out case by case."""
    if shape in ((), (1, 1)):
        return [[values.flat[0]] * (r + 1)] * lanes
    if len(shape) == 1 and shape[0] == r + 1 and not (lanes > 1 and lanes == r + 1):
        return [list(values)] * lanes
    if len(shape) == 2 and shape[0] == 1 and shape[1] >= r + 1:
        return [list(values[0, : r + 1])] * lanes
    if len(shape) == 2 and shape[0] == lanes and shape[1] == 1:
        return [[values[l, 0]] * (r + 1) for l in range(lanes)]
    if len(shape) == 2 and shape[0] == lanes and shape[1] >= r + 1:
        return [list(values[l, : r + 1]) for l in range(lanes)]
    return None


@given(seeds())
@settings(max_examples=examples(2000))
@counted("BatchLaw.step reference shapes")
def test_a_batch_reference_is_read_by_one_rule(rng):
    plant = pick(rng, [SHIP, INTERNAL, sr.models.Expression(3, 0, f="0.5*x3", g="1")])
    r, m = plant.r, plant.eta_dim
    lanes = int(pick(rng, [1, 2, 3, 4, 8, 9, int(rng.integers(1, 20))]))
    dims = int(rng.integers(0, 4))
    sizes = [1, 2, 3, 4, 5, lanes, lanes + 1, r, r + 1, r + 2]
    shape = tuple(int(pick(rng, [s for s in sizes if s > 0])) for _ in range(dims))
    values = rng.uniform(-0.3, 0.3, shape)
    ctrl = sr.SMPC(lam=[0.2, -0.3][: r - 1] if r > 2 else [-0.5])
    batch = ctrl.bind(plant, batch=lanes)
    xi, eta = rng.uniform(-0.1, 0.1, (lanes, r)), rng.uniform(-0.1, 0.1, (lanes, m))
    want = lane_reference(shape, values, lanes, r)
    if want is None:
        with pytest.raises(sr.ParameterError) as info:
            batch.step(xi, eta, values)
        assert info.value.name == "reference" and batch.k == 0
        if shape == (lanes,):
            assert "one value per lane or one preview" in str(info.value)
        return
    u = batch.step(xi, eta, values)
    for lane in range(lanes):
        single = ctrl.bind(plant).step(xi[lane], eta[lane], want[lane])
        assert u[lane] == single, (shape, lane)


def test_a_single_law_reference_is_a_number_or_a_preview():
    law = sr.SMPC(lam=[-0.5]).bind(SHIP)
    xi = (0.01, 0.02)
    want = copy.deepcopy(law).step(xi, reference=[0.1, 0.2, 0.3])
    for preview in ((0.1, 0.2, 0.3), [0.1, 0.2, 0.3], np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.2, 0.3, 9.0])):
        assert copy.deepcopy(law).step(xi, (), preview) == want
    for bad in (np.zeros((1, 3)), np.zeros((3, 1)), [0.1, 0.2]):
        with pytest.raises((sr.ParameterError, sr.ArgumentTypeError)) as info:
            law.step(xi, reference=bad)
        assert named(info.value, {"reference"})


# ---------------------------------------------------------------------------------------
# Checkpoints: the law they belong to, and values within its limits


def laws():
    """Laws whose memories differ in meaning, some of the same length."""
    box = dict(u_min=-0.1, u_max=0.1)
    return {
        "plain": (sr.SMPC(lam=[-0.5], **box), SHIP),
        "plain on InternalBenchmark": (sr.SMPC(lam=[-0.5], **box), INTERNAL),
        "rate": (sr.SMPC(lam=[-0.5], du_max=0.02, **box), SHIP),
        "rate weight": (sr.SMPC(lam=[-0.5], rate_weight=0.5, **box), SHIP),
        "horizon 2": (sr.SMPC(lam=[-0.5], horizon=2, **box), SHIP),
        "horizon 3": (sr.SMPC(lam=[-0.5], horizon=3, **box), SHIP),
        "reaching": (sr.ReachingLawSMC(lam=[-0.5], q=1.0, eps=0.01, ts=0.1, **box), SHIP),
        "reaching with rate": (sr.ReachingLawSMC(lam=[-0.5], q=1.0, eps=0.01, ts=0.1, du_max=0.02, **box), SHIP),
        "r = 3": (sr.SMPC(lam=[0.2, -0.3], **box), sr.models.Expression(3, 0, f="x3", g="1")),
    }


def stepped(ctrl, model, steps, batch=None):
    law = ctrl.bind(model, batch=batch)
    r, m = model.r, model.eta_dim
    for k in range(steps):
        shape = (r,) if batch is None else (batch, r)
        eta_shape = (m,) if batch is None else (batch, m)
        law.step(np.full(shape, 0.03 + 0.01 * k), np.zeros(eta_shape), reference=0.2)
    return law


@pytest.mark.parametrize("batch", [None, 9])
def test_a_checkpoint_continues_only_its_own_law(batch):
    built = laws()
    for (a, (ca, ma)), (b, (cb, mb)) in itertools.product(built.items(), repeat=2):
        for steps in (0, 3):
            state = stepped(ca, ma, steps, batch).state
            target = stepped(cb, mb, 2, batch)
            before = target.state
            twin = copy.deepcopy(target)
            if state["law"] == before["law"]:
                # The same kind, memory and model shape: the numbers mean the same (a law
                # retuned, a rate limit for a rate weight).
                assert a == b or {a, b} == {"rate", "rate weight"}, (a, b)
                target.set_state(state)
                assert target.state == state
                continue
            with pytest.raises(sr.MismatchError, match="a checkpoint continues only a law") as info:
                target.set_state(state)
            assert state["law"]["kind"] in str(info.value), (a, b)
            assert target.state == before
            xi = np.full((batch, mb.r) if batch else mb.r, 0.01)
            eta = np.zeros((batch, mb.eta_dim) if batch else mb.eta_dim)
            np.testing.assert_array_equal(target.step(xi, eta, 0.1), twin.step(xi, eta, 0.1))


def test_a_state_written_without_its_law_is_still_read():
    law = stepped(sr.SMPC(lam=[-0.5], du_max=0.02, u_min=-0.1, u_max=0.1), SHIP, 4)
    old = {k: v for k, v in law.state.items() if k != "law"}
    resumed = sr.SMPC(lam=[-0.5], du_max=0.02, u_min=-0.1, u_max=0.1).bind(SHIP)
    resumed.set_state(old)
    assert resumed.state == law.state
    assert resumed.step((0.01, 0.02), reference=0.1) == law.step((0.01, 0.02), reference=0.1)


@given(seeds())
@settings(max_examples=examples(2000))
@counted("set_state values")
def test_a_checkpoint_value_outside_the_law_limits_is_refused(rng):
    lo, hi = sorted(rng.uniform(-2, 2, 2))
    u_prev0 = float(pick(rng, [0.0, lo, hi, rng.uniform(-5, 5)]))
    kind = pick(rng, ["rate", "horizon", "reaching"])
    limits = dict(u_min=float(lo), u_max=float(hi), du_max=0.05, u_prev0=u_prev0)
    if kind == "reaching":
        ctrl = sr.ReachingLawSMC(lam=[-0.5], q=1.0, eps=0.01, ts=0.1, **limits)
    else:
        ctrl = sr.SMPC(lam=[-0.5], horizon=3 if kind == "horizon" else 1, **limits)
    lanes = int(pick(rng, [1, 3, 8, 11]))
    law = stepped(ctrl, SHIP, int(rng.integers(0, 3)), batch=lanes)
    state = law.state
    lane = int(rng.integers(0, lanes))
    u_at = len(state["memory"][lane]) - (4 if kind == "horizon" else 1)  # u(k-1): after s_m, before the plan
    value = float(pick(rng, [rng.uniform(-3, 3), lo, hi, u_prev0, math.nan, math.inf, -math.inf, 1e308]))
    where = pick(rng, ["u", "other", "last"] if state["last"] else ["u", "other"])
    memory = [list(row) for row in state["memory"]]
    last = [list(row) for row in state["last"]]
    if where == "u":
        memory[lane][u_at] = value
        # the box, or on the way from u_prev0 into it (the rate limit walks the input there)
        ok = math.isfinite(value) and min(lo, u_prev0) <= value <= max(hi, u_prev0)
    elif where == "other":
        if len(memory[lane]) < 2:
            return
        i = int(pick(rng, [j for j in range(len(memory[lane])) if j != u_at]))
        memory[lane][i] = value
        ok = math.isfinite(value)  # s_m(k) or an input of the plan: any finite number
    else:
        last[lane][int(rng.integers(0, 4))] = value
        ok = math.isfinite(value)
    hostile = dict(state, memory=memory, last=last)
    fresh = ctrl.bind(SHIP, batch=lanes)
    if ok:
        fresh.set_state(hostile)
        assert fresh.state == hostile
        return
    with pytest.raises(sr.ParameterError) as info:
        fresh.set_state(hostile)
    assert info.value.name.startswith(f'state["{"last" if where == "last" else "memory"}"][{lane}]'), info.value.name
    assert fresh.state == ctrl.bind(SHIP, batch=lanes).state
