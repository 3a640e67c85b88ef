"""Property suites of the controllers: ``SMPC``, ``ReachingLawSMC`` and ``BoundaryLayerSMC``
built from generated parameters, each valid or hostile. An independent statement of every
parameter's range (below) says which are valid: the constructor must succeed exactly then,
its ``params`` must give back what was passed, and a short run must match the oracle; else
it must raise a ``TypeError``/``ValueError`` naming one of the invalid parameters."""

from __future__ import annotations

import math
import numbers
import pickle
from fractions import Fraction

import numpy as np
import oracle
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    hostile_number,
    number_as,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr


def real(v) -> bool:
    """A real number by the package's rule: ints and floats (Python's, numpy's, ``Fraction``),
    0-d real arrays; never a bool."""
    if isinstance(v, np.ndarray):
        return v.ndim == 0 and v.dtype.kind in "iuf"
    return isinstance(v, (int, float, np.integer, np.floating, Fraction)) and not isinstance(v, (bool, np.bool_))


def value(v) -> float:
    """The float a real number stands for (``inf`` beyond the float range)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf


def fits(v) -> bool:
    """A real number within the float range (an int of 400 digits is not)."""
    try:
        float(v)
        return True
    except OverflowError:
        return False


def finite(v) -> bool:
    return real(v) and fits(v) and math.isfinite(value(v))


def optional_finite(v) -> bool:
    return v is None or finite(v)


def lam_entries(v):
    """``lam`` as a list of floats if it is a 1-D sequence of finite real numbers, else None."""
    if isinstance(v, (str, bytes)) or v is None:
        return None
    if isinstance(v, np.ndarray):
        if v.ndim != 1 or v.dtype.kind not in "iufO":
            return None
        v = v.tolist()
    try:
        items = list(v)
    except TypeError:
        return None
    if not all(finite(x) for x in items) or len(items) > 1024:
        return None
    return [float(x) for x in items]


def schur(lam) -> bool:
    roots = np.roots([1.0, *lam[::-1]]) if lam else np.array([])
    return bool(np.all(np.abs(roots) < 1.0))


def invalid_actuator(p: dict) -> set:
    bad = set()
    for name in ("u_min", "u_max"):
        if not optional_finite(p[name]):
            bad.add(name)
    if not bad and p["u_min"] is not None and p["u_max"] is not None and value(p["u_min"]) > value(p["u_max"]):
        bad |= {"u_min", "u_max"}
    if p["du_max"] is not None and not (finite(p["du_max"]) and value(p["du_max"]) > 0):
        bad.add("du_max")
    if p["du_min"] is not None and not (finite(p["du_min"]) and value(p["du_min"]) < 0):
        bad.add("du_min")
    if not finite(p["u_prev0"]):
        bad.add("u_prev0")
    lam = lam_entries(p["lam"])
    if lam is None or not schur(lam):
        bad.add("lam")
    return bad


def invalid_smpc(p: dict) -> set:
    """The parameters of ``SMPC(**p)`` outside their documented ranges."""
    bad = invalid_actuator(p)
    h = p["horizon"]
    integer = (isinstance(h, (int, np.integer)) and not isinstance(h, (bool, np.bool_))) or (
        isinstance(h, np.ndarray) and h.ndim == 0 and h.dtype.kind in "iu"
    )
    if not (integer and 1 <= int(h) <= 256):
        bad.add("horizon")
    if not (finite(p["rate_weight"]) and value(p["rate_weight"]) >= 0):
        bad.add("rate_weight")
    if not (real(p["gamma"]) and fits(p["gamma"]) and -1 < value(p["gamma"]) < 1):
        bad.add("gamma")
    if not (real(p["sigma"]) and fits(p["sigma"]) and 0 <= value(p["sigma"]) < 1):
        bad.add("sigma")
    if not (finite(p["weight"]) and value(p["weight"]) >= 0):
        bad.add("weight")
    return bad


def invalid_reaching(p: dict) -> set:
    """The parameters of ``ReachingLawSMC(**p)`` outside their documented ranges."""
    bad = invalid_actuator(p)
    ts_ok = finite(p["ts"]) and value(p["ts"]) > 0
    q_ok = finite(p["q"]) and value(p["q"]) > 0
    if not ts_ok:
        bad.add("ts")
    if not q_ok:
        bad.add("q")
    if ts_ok and q_ok and not 1 - value(p["q"]) * value(p["ts"]) > 0:
        bad |= {"q", "ts"}
    if not (finite(p["eps"]) and value(p["eps"]) >= 0):
        bad.add("eps")
    if p["phi"] is not None and not (finite(p["phi"]) and value(p["phi"]) > 0):
        bad.add("phi")
    return bad


#: Values at the edges of each parameter's range, and a little beyond.
EDGES = {
    "gamma": [1.0, -1.0, 0.999999, -0.999999, 1.0000001, np.nextafter(1.0, 2.0)],
    "sigma": [1.0, -1e-300, 0.0, -0.0, np.nextafter(1.0, 0.0)],
    "weight": [-1e-300, 0.0, 1e300],
    "rate_weight": [-1e-300, 0.0, 1e300],
    "u_min": [None, -1e300],
    "u_max": [None, 1e300],
    "du_max": [0.0, -0.0, 1e-300, -1.0],
    "du_min": [0.0, 1e-300, -1e-300, 1.0],
    "u_prev0": [1e300, -0.0],
    "horizon": [0, 1, 256, 257, -1, 2**63, np.int8(3), np.array(2), 2.0],
    "q": [0.0, 10.0, 9.999, 1e-300],
    "ts": [0.0, 1e-300, 1e300],
    "eps": [-1e-300, 0.0],
    "phi": [None, 0.0, -1.0, 1e-300],
}


def hostile_lam(rng, entries: int):
    """A ``lam`` that is not one: roots on or outside the unit circle, NaN, wrong types,
    too long, 2-D."""
    return pick(
        rng,
        [
            gen.schur_lam(rng, entries, radius=1.0) if entries else [],
            [x * 1.2 + 1.1 for x in gen.schur_lam(rng, max(entries, 1))],
            [math.nan] * max(entries, 1),
            [math.inf],
            ["-0.5"],
            [True],
            "-0.5",
            -0.5,
            None,
            np.array([[-0.5]]),
            np.array([-0.5 + 0j]),
            [0.0] * 1025,
            [10**400],
            {"a": 1},
        ],
    )


def param_value(rng, name: str, valid, hostile: bool):
    """The valid value as some number type, or (when ``hostile``) an edge or hostile value."""
    if not hostile:
        if valid is None or isinstance(valid, list):
            return valid
        return number_as(rng, valid) if not isinstance(valid, int) else pick(rng, [valid, np.int64(valid)])
    if name == "lam":
        return None  # set by the caller (it knows the plant's r)
    return pick(rng, [*EDGES.get(name, []), hostile_number(rng), pick(rng, NOT_NUMBERS)])


def smpc_params(rng) -> dict:
    act = gen.actuator(rng)
    return dict(
        lam=gen.schur_lam(rng, int(rng.integers(0, 4))),
        gamma=gen.uniform(rng, -0.99, 0.99),
        sigma=gen.uniform(rng, 0.0, 0.99),
        weight=pick(rng, [0.0, gen.uniform(rng, 0.0, 1e-9)]),
        **act,
        horizon=pick(rng, [1, 1, 1, int(rng.integers(2, 6))]),
        rate_weight=pick(rng, [0.0, gen.uniform(rng, 0.0, 1.0)]),
    )


def reaching_params(rng) -> dict:
    ts = gen.uniform(rng, 0.01, 1.0)
    return dict(
        lam=gen.schur_lam(rng, int(rng.integers(0, 4))),
        q=gen.uniform(rng, 0.01, 0.99) / ts,
        eps=gen.uniform(rng, 0.0, 0.1),
        ts=ts,
        **gen.actuator(rng),
        phi=pick(rng, [None, gen.uniform(rng, 1e-3, 1.0)]),
    )


def plant_for(r: int):
    """A plant of relative degree ``r`` and its oracle twin: the ship for ``r = 2``, else
    ``x_r(k+1) = 0.5 x_r + 0.1 x_1 + 2 u + d``."""
    if r == 2:
        return sr.models.ShipCourse(), oracle.oracle_for(sr.models.ShipCourse())
    f = f"0.5*x{r} + 0.1*x1"
    plant = sr.models.Expression(r, 0, f=f, g="2")
    twin = oracle.OraclePlant(
        r, 0, lambda x, eta: 0.5 * x[r - 1] + 0.1 * x[0], lambda x, eta: 2.0, lambda x, eta: [], 1.0
    )
    return plant, twin


def check_built(ctrl, given: dict, kind: str, rng) -> None:
    """A built controller reports what it was given, pickles, and runs as the oracle does."""
    for name, v in given.items():
        got = ctrl.params[name]
        if name == "lam":
            assert got == [float(x) for x in lam_entries(v)]
        elif v is None or name == "horizon":
            assert got == (None if v is None else int(v)), name
        else:
            assert got == value(v) and type(got) is float, name
    back = pickle.loads(pickle.dumps(ctrl))
    assert type(back) is type(ctrl) and back.params == ctrl.params
    assert type(ctrl)(**ctrl.params).params == ctrl.params
    r = ctrl.r
    plant, twin = plant_for(r)
    steps = 6
    yd = rng.uniform(-0.5, 0.5, steps + r)
    x0 = rng.uniform(-0.5, 0.5, r)
    res = sr.simulate(plant, ctrl, steps, yd, x0, disturbance=0.01)
    p = ctrl.params
    if kind == "smpc" and p["horizon"] == 1 and p["rate_weight"] == 0:
        law = oracle.SmpcLaw(twin, p["lam"], p["gamma"], p["sigma"], p["weight"], p["u_min"], p["u_max"], p["du_min"], p["du_max"], p["u_prev0"], p["integral_gain"])  # fmt: skip
    elif kind == "reaching":
        law = oracle.ReachingLaw(twin, p["lam"], p["q"], p["eps"], p["ts"], p["phi"], p["u_min"], p["u_max"], p["du_min"], p["du_max"], p["u_prev0"])  # fmt: skip
    else:
        # the horizon law (or a rate weight): no closed form; every input is feasible (a fixed
        # point of the projection on the box and the rate interval)
        u_prev = p["u_prev0"]
        for u in res.u[: res.diverged_at]:
            if p["du_min"] is None and p["du_max"] is None:
                feasible = min(max(u, -math.inf if p["u_min"] is None else p["u_min"]), math.inf if p["u_max"] is None else p["u_max"])  # fmt: skip
            else:
                feasible = oracle.rate_limited(u, u_prev, p["du_min"], p["du_max"], p["u_min"], p["u_max"])
            assert math.isclose(u, feasible, rel_tol=1e-9, abs_tol=1e-9), (u, feasible)
            u_prev = u
        return
    valid = steps if res.diverged_at is None else res.diverged_at
    for k in range(valid):
        u, s, s_bar = law.step(list(res.x[k]), [], yd[k : k + r + 1])
        if not abs(u) < 1e12:
            break
        assert math.isclose(res.u[k], u, rel_tol=1e-7, abs_tol=1e-9), (k, res.u[k], u)
        assert math.isclose(res.s[k], s, rel_tol=1e-7, abs_tol=1e-12), (k, res.s[k], s)


def controller_case(rng, names_hostile: frozenset, kind: str):
    valid = smpc_params(rng) if kind == "smpc" else reaching_params(rng)
    given = {}
    for name, v in valid.items():
        given[name] = param_value(rng, name, v, name in names_hostile)
    if "lam" in names_hostile:
        given["lam"] = hostile_lam(rng, len(valid["lam"]))
    return given


SMPC_NAMES = [
    "lam",
    "gamma",
    "sigma",
    "weight",
    "u_min",
    "u_max",
    "du_max",
    "du_min",
    "u_prev0",
    "horizon",
    "rate_weight",
]
REACHING_NAMES = ["lam", "q", "eps", "ts", "u_min", "u_max", "phi", "du_max", "du_min", "u_prev0"]


def subsets(names):
    return st.lists(st.sampled_from(names), max_size=3, unique=True).map(frozenset)


@property_test("SMPC", 2200, seeds(), subsets(SMPC_NAMES))
def test_smpc_is_built_exactly_from_valid_parameters(rng, hostile):
    given_ = controller_case(rng, hostile, "smpc")
    bad = invalid_smpc(given_)
    ctrl = outcome(lambda: sr.SMPC(**given_), bad)
    if isinstance(ctrl, Rejected):
        assert bad, ctrl.error
    else:
        assert not bad, f"accepted {sorted(bad)} = {[given_[b] for b in sorted(bad)]}"
        check_built(ctrl, given_, "smpc", rng)


@property_test("ReachingLawSMC/BoundaryLayerSMC", 2200, seeds(), subsets(REACHING_NAMES), st.booleans())
def test_baselines_are_built_exactly_from_valid_parameters(rng, hostile, boundary_layer):
    given_ = controller_case(rng, hostile, "reaching")
    if boundary_layer:
        cls = sr.BoundaryLayerSMC
        if given_["phi"] is None and "phi" not in hostile:
            given_["phi"] = 0.1
        bad = invalid_reaching(given_) | ({"phi"} if given_["phi"] is None else set())
    else:
        cls = sr.ReachingLawSMC
        bad = invalid_reaching(given_)
    ctrl = outcome(lambda: cls(**given_), bad)
    if isinstance(ctrl, Rejected):
        assert bad, ctrl.error
    else:
        assert not bad, f"accepted {sorted(bad)} = {[given_[b] for b in sorted(bad)]}"
        assert type(ctrl) is cls
        check_built(ctrl, given_, "reaching", rng)


def test_the_range_statement_is_the_documented_one():
    """The oracle's ranges agree with the core's exported intervals."""
    lo, hi, lo_closed, hi_closed, _ = sr._core.SMPC_RANGES["gamma"]
    assert (lo, hi, lo_closed, hi_closed) == (-1.0, 1.0, False, False)
    lo, hi, lo_closed, hi_closed, _ = sr._core.SMPC_RANGES["sigma"]
    assert (lo, hi, lo_closed, hi_closed) == (0.0, 1.0, True, False)
    assert isinstance(sr.SMPC(lam=[-0.5]).gamma, numbers.Real)
