"""Property suite of the step API: ``controller.bind(model)`` and ``bind(model, batch=n)``,
``BoundLaw.step`` / ``BatchLaw.step`` over generated samples in every layout, against the
oracle law stepped alongside (and each batch lane against a single law fed that lane), with
checkpoints (``state``/``set_state``, pickling, ``reset``) along the way; hostile samples,
states and bindings keep the contract and leave the law as it was."""

from __future__ import annotations

import math
import pickle

import numpy as np
import oracle
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    hostile_array,
    hostile_integer,
    hostile_number,
    in_layout,
    in_layout_2d,
    number_as,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr


def oracle_law(law: gen.Law, model):
    c, twin = law.params, oracle.oracle_for(model)
    limits = (c["du_min"], c["du_max"], c["u_prev0"])
    if law.kind == "smpc":
        return oracle.SmpcLaw(
            twin, c["lam"], c["gamma"], c["sigma"], c["weight"], c["u_min"], c["u_max"], *limits, c["integral_gain"]
        )
    return oracle.ReachingLaw(twin, c["lam"], c["q"], c["eps"], c["ts"], c["phi"], c["u_min"], c["u_max"], *limits)


def sample(rng, r: int, m: int, lanes=None):
    """One sample: ``xi``, ``eta`` and the reference, as handed over and as float64 values
    (per lane for a batch); the reference a number, a preview, or (batch) one per lane."""
    shape = (r,) if lanes is None else (lanes, r)
    xi = rng.uniform(-1, 1, shape)
    eta = rng.uniform(-1, 1, (m,) if lanes is None else (lanes, m))
    layout = in_layout if lanes is None else in_layout_2d
    given_xi = layout(rng, xi)
    given_eta = None if m == 0 and rng.random() < 0.5 else layout(rng, eta)
    kind = pick(rng, ["number", "preview", "long preview"] + (["per lane"] if lanes else []))
    if kind == "number":
        x = gen.uniform(rng, -1, 1)
        ref, preview = number_as(rng, x), np.full(r + 1, x)
    elif kind == "per lane":
        preview = rng.uniform(-1, 1, (lanes, r + 1))
        ref = in_layout_2d(rng, preview)
    else:
        preview = rng.uniform(-1, 1, r + 1 + (3 if kind == "long preview" else 0))
        # A batch's shared preview: (r + 1,), or one row (1, >= r + 1) (the only way to give
        # a longer one, and when lanes = r + 1 the only unambiguous one).
        one_row = lanes is not None and (kind == "long preview" or lanes == r + 1 or rng.random() < 0.3)
        ref = in_layout_2d(rng, preview[None, :]) if one_row else in_layout(rng, preview)
        preview = preview[: r + 1]
    return (given_xi, given_eta, ref), (xi, eta, preview)


def close(a, b) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9 * max(1.0, abs(b))) or (abs(b) > 1e12)


@property_test("step API (bind, BoundLaw, BatchLaw)", 1100, seeds())
def test_a_bound_law_steps_as_the_oracle_law(rng):
    plant = gen.plant(rng)
    law = gen.law(rng, plant.r)
    model = gen.model(rng, plant) or plant
    bound = law.controller.bind(model)
    want = oracle_law(law, model)
    assert (bound.r, bound.eta_dim, bound.k, bound.last) == (plant.r, plant.eta_dim, 0, None)
    taken = 0
    for k in range(int(rng.integers(1, 12))):
        (xi, eta, ref), (xi_v, eta_v, preview) = sample(rng, plant.r, plant.eta_dim)
        u = bound.step(xi, eta, ref)
        u_o, s_o, s_bar_o = want.step(list(xi_v), list(eta_v), list(preview))
        assert close(u, u_o), (k, u, u_o)
        taken += 1
        last = bound.last
        assert last["u"] == u and close(last["s"], s_o) and close(last["s_bar"], s_bar_o) and bound.k == taken
        event = rng.random()
        if event < 0.15:  # a checkpoint, continued by a new law
            state = bound.state
            bound = law.controller.bind(model)
            bound.set_state(state)
            assert bound.state == state
        elif event < 0.25:  # pickled and back
            bound = pickle.loads(pickle.dumps(bound))
            assert bound.k == taken
        elif event < 0.3:
            bound.reset()
            want, taken = oracle_law(law, model), 0
            assert (bound.k, bound.last) == (0, None)


@property_test("step API (bind, BoundLaw, BatchLaw)", 500, seeds())
def test_each_batch_lane_is_a_single_law(rng):
    plant = gen.plant(rng)
    law = gen.law(rng, plant.r)
    model = gen.model(rng, plant) or plant
    lanes = int(pick(rng, [1, 2, 7, 8, 9, 17, int(rng.integers(1, 40))]))
    batch = law.controller.bind(model, batch=pick(rng, [lanes, lanes, np.int64(lanes), np.array(lanes)]))
    singles = [law.controller.bind(model) for _ in range(lanes)]
    assert batch.batch == lanes
    for _ in range(int(rng.integers(1, 6))):
        (xi, eta, ref), (xi_v, eta_v, preview) = sample(rng, plant.r, plant.eta_dim, lanes)
        u = batch.step(xi, eta, ref)
        assert u.shape == (lanes,)
        for i, single in enumerate(singles):
            lane_ref = preview[i] if preview.ndim == 2 else preview
            want = single.step(xi_v[i], eta_v[i], lane_ref)
            assert u[i] == want or (math.isnan(u[i]) and math.isnan(want)), (i, u[i], want)


def hostile_sample(rng, name: str, r: int, m: int, lanes=None):
    """A hostile ``xi``, ``eta`` or reference (for a batch: of the batch's shapes)."""
    n = r if name == "xi" else m if name == "eta" else r + 1
    if lanes is None:
        return pick(rng, [hostile_array(rng, n), hostile_number(rng) if name != "reference" else hostile_array(rng, n)])
    shape = (lanes, n)
    return pick(
        rng,
        [
            np.zeros((lanes + 1, n)),
            np.zeros((lanes, n + 1)) if name != "reference" else np.zeros((lanes + 1, n)),
            np.zeros(shape, dtype=bool),
            np.zeros(shape, dtype=complex),
            np.full(shape, "0.1"),
            np.full(shape, math.nan),
            np.full(shape, math.inf),
            np.zeros((lanes, n, 1)),
            [[0.1] * n] * (lanes - 1) + [["x"] * n],
            hostile_number(rng),
            hostile_array(rng, n),
        ],
    )


@property_test(
    "step API (bind, BoundLaw, BatchLaw)",
    900,
    seeds(),
    st.sampled_from(["xi", "eta", "reference", "state", "bind"]),
    st.booleans(),
)
def test_hostile_samples_leave_the_law_as_it_was(rng, what, batched):
    plant = gen.plant(rng)
    law = gen.law(rng, plant.r)
    r, m = plant.r, plant.eta_dim
    lanes = int(rng.integers(1, 12)) if batched else None
    if what == "bind":
        model = pick(rng, [*NOT_NUMBERS, sr.models.Expression(r + 1, 0, "x1", "1"), law.controller])
        # 2**63 lanes and more: a MemoryError naming the request (it aborted the interpreter
        # before defect 2 of issue #16 was fixed), or a ValueError beyond 64 bits.
        batch = pick(rng, [None, lanes, hostile_integer(rng), 2**40])
        outcome(
            lambda: law.controller.bind(pick(rng, [plant, model]), batch=batch),
            {"model", "batch", "lam"},
            sizes=frozenset({"batch"}),
        )
        return
    bound = law.controller.bind(plant, batch=lanes) if lanes else law.controller.bind(plant)
    for _ in range(int(rng.integers(0, 3))):  # some history first
        (xi, eta, ref), _ = sample(rng, r, m, lanes)
        bound.step(xi, eta, ref)
    before = bound.state
    if what == "state":
        state = dict(before)
        key = pick(rng, ["k", "memory", "last", "whole", "missing"])
        if key == "whole":
            state = pick(rng, NOT_NUMBERS)
        elif key == "missing":
            state.pop(pick(rng, ["k", "memory", "last"]))
        else:
            state[key] = pick(
                rng, [*NOT_NUMBERS, -1, 2**64, [[math.nan]], [["x"]], [[0.0] * 7], [[0.0, 0.0, 0.0]] * 40]
            )
        result = outcome(lambda: bound.set_state(state), {"state", 'state["k"]', 'state["memory"]', 'state["last"]'})
    else:
        (xi, eta, ref), _ = sample(rng, r, m, lanes)
        args = {"xi": xi, "eta": eta, "reference": ref}
        args[what] = hostile_sample(rng, what, r, m, lanes)
        result = outcome(lambda: bound.step(args["xi"], args["eta"], args["reference"]), {what, "g", "u"})
    if isinstance(result, Rejected):
        assert bound.state == before  # "a bad sample raises and leaves the law unchanged"
    elif what != "state":
        assert bound.k == before["k"] + 1  # a hostile-looking but valid sample (a 0-d array, a long preview)
