"""Property suites of the user-defined plants: ``models.Expression`` (generated equations,
checked against a Python evaluator of the same trees with a rounding-error bound, and in
closed loop against the oracle) and ``models.PythonPlant`` (callables that compute, return
hostile values or raise), each with hostile constructor arguments."""

from __future__ import annotations

import math
import pickle

import numpy as np
import oracle
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    check_trajectory,
    hostile_integer,
    hostile_number,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr

EPS = np.finfo(float).eps
CTRL = {1: sr.SMPC(lam=[]), 2: sr.SMPC(lam=[-0.5]), 3: sr.SMPC(lam=[0.06, -0.5])}


# ---------------------------------------------------------------------------------------
# Expression trees with a Python evaluator and a rounding-error bound


class Tree:
    """An expression: its source text and its value with a bound on its rounding error
    (in units of the rounding ``EPS`` of the magnitudes involved), by first-order error
    propagation: ``E(a + b) = E(a) + E(b) + |a + b|``, ``E(a * b) = |b| E(a) + |a| E(b) + |a b|``..."""

    def __init__(self, text: str, evaluate):
        self.text, self.evaluate = text, evaluate  # evaluate(env) -> (value, bound)


def leaf_name(name: str) -> Tree:
    return Tree(name, lambda env: (env[name], 0.0))


def leaf_number(v: float) -> Tree:
    return Tree(repr(v), lambda env: (v, 0.0))


def _binary(op: str, a: Tree, b: Tree) -> Tree:
    def evaluate(env):
        (x, ex), (y, ey) = a.evaluate(env), b.evaluate(env)
        with np.errstate(all="ignore"):
            x64, y64 = np.float64(x), np.float64(y)
            if op == "+":
                v, e = x64 + y64, ex + ey
            elif op == "-":
                v, e = x64 - y64, ex + ey
            elif op == "*":
                v, e = x64 * y64, abs(y) * ex + abs(x) * ey
            else:
                v, e = x64 / y64, ex / abs(y) + abs(x) * ey / (y * y)
        return float(v), e + abs(float(v))

    return Tree(f"({a.text} {op} {b.text})", evaluate)


def _power(a: Tree, n: int) -> Tree:
    """``a^n`` for a literal integer: repeated multiplication, as the core computes it."""

    def evaluate(env):
        x, ex = a.evaluate(env)
        with np.errstate(all="ignore"):
            p = np.float64(1.0) if n == 0 else np.float64(x)
            for _ in range(1, abs(n)):
                p = p * np.float64(x)
            v = 1.0 / p if n < 0 else p
            v = float(v)
            e = abs(n) * (abs(v) / abs(x) if x != 0 else 0.0) * ex + abs(n) * abs(v)
        return v, e

    return Tree(f"({a.text})^{n}" if n >= 0 else f"({a.text})^({n})", evaluate)


# f(a), |f'| on the whole line (or what bounds it for the arguments built here), and the
# function's own error in units of EPS |f(a)|.
FUNCTIONS = {
    "sin": (np.sin, lambda x: 1.0),
    "cos": (np.cos, lambda x: 1.0),
    "tanh": (np.tanh, lambda x: 1.0),
    "atan": (np.arctan, lambda x: 1.0),
    "abs": (np.abs, lambda x: 1.0),
    "exp": (np.exp, np.exp),
}


def _call(name: str, a: Tree) -> Tree:
    f, slope = FUNCTIONS[name]

    def evaluate(env):
        x, ex = a.evaluate(env)
        with np.errstate(all="ignore"):
            v = float(f(np.float64(x)))
            e = float(slope(x)) * ex + 4 * abs(v) + 4 * EPS  # 4 ulp, and a tiny absolute floor near zero
        return v, e

    return Tree(f"{name}({a.text})", evaluate)


def _min_max(name: str, a: Tree, b: Tree) -> Tree:
    def evaluate(env):
        (x, ex), (y, ey) = a.evaluate(env), b.evaluate(env)
        return (min(x, y) if name == "min" else max(x, y)), max(ex, ey)

    return Tree(f"{name}({a.text}, {b.text})", evaluate)


def tree(rng, names: list[str], depth: int) -> Tree:
    """A random tree of ``+ - * /`` (dividing by ``1 + a^2`` only), ``^n``, the functions
    above (``exp`` of a bounded argument) and ``min``/``max`` over ``names`` and literals."""
    if depth == 0 or rng.random() < 0.25:
        if names and rng.random() < 0.7:
            return leaf_name(pick(rng, names))
        return leaf_number(float(np.round(rng.uniform(-3, 3), int(rng.integers(0, 4)))))
    kind = pick(rng, ["+", "-", "*", "/", "^", "call", "exp", "minmax"])
    a = tree(rng, names, depth - 1)
    if kind in "+-*":
        return _binary(kind, a, tree(rng, names, depth - 1))
    if kind == "/":
        b = tree(rng, names, depth - 1)
        return _binary("/", a, _binary("+", leaf_number(1.0), _power(b, 2)))
    if kind == "^":
        return _power(a, int(pick(rng, [0, 1, 2, 3, 4, -1, -2])))
    if kind == "exp":
        return _call("exp", _call("tanh", a))
    if kind == "minmax":
        return _min_max(pick(rng, ["min", "max"]), a, tree(rng, names, depth - 1))
    return _call(pick(rng, ["sin", "cos", "tanh", "atan", "abs"]), a)


def close(got: float, value: float, bound: float) -> bool:
    """``got`` is within the error bound of the oracle's ``value`` (both carry rounding)."""
    if not (math.isfinite(value) and math.isfinite(bound)):
        return True  # an overflow in the oracle (not generated for the closed loop below)
    return abs(got - value) <= 8 * EPS * (bound + abs(value)) + 1e-300


def expression_case(rng):
    """A valid Expression: ``f``, ``g`` (bounded away from zero), ``p``, ``dgain`` trees."""
    r, m = int(rng.integers(1, 4)), int(rng.integers(0, 3))
    n_params = int(rng.integers(0, 3))
    params = {f"k{i}": gen.uniform(rng, -2, 2) for i in range(n_params)}
    states = [f"x{i + 1}" for i in range(r)] + [f"eta{i + 1}" for i in range(m)]
    names = states + list(params)
    depth = int(rng.integers(1, 5))
    f = tree(rng, names, depth)
    g = _binary(
        "+",
        leaf_number(float(np.round(rng.uniform(1, 2), 2))),
        _binary("*", leaf_number(0.5), _call("tanh", tree(rng, names, depth))),
    )
    # p: a contraction of eta plus a bounded input from the states (keeps eta moderate)
    p = [
        _binary("+", _binary("*", leaf_number(0.5), leaf_name(f"eta{i + 1}")), _call("sin", tree(rng, names, depth)))
        for i in range(m)
    ]
    dgain = tree(rng, list(params), 2) if rng.random() < 0.5 else leaf_number(1.0)
    return dict(r=r, eta_dim=m, f=f, g=g, p=p, dgain=dgain, params=params)


def environment(case, xi, eta, params=None):
    env = {f"x{i + 1}": float(v) for i, v in enumerate(xi)}
    env.update({f"eta{i + 1}": float(v) for i, v in enumerate(eta)})
    env.update(params if params is not None else case["params"])
    return env


def build(case):
    return sr.models.Expression(
        case["r"],
        case["eta_dim"],
        case["f"].text,
        case["g"].text,
        [t.text for t in case["p"]],
        case["dgain"].text,
        case["params"],
    )


def twin(case, conditioning: list):
    """The oracle plant of an Expression case, from the Python evaluator; each evaluation
    appends its relative error bound to ``conditioning`` (a chaotic term, as ``sin(a^-2)``
    near ``a = 0``, makes two correct evaluations of the same run part)."""

    def evaluated(t, x, eta):
        value, bound = t.evaluate(environment(case, x, eta))
        conditioning.append(EPS * bound / max(abs(value), 1e-300))
        return value

    def internal(x, eta):
        values = [evaluated(t, x, eta) for t in case["p"]]
        worst = max(conditioning[-len(values) :], default=0.0)
        del conditioning[len(conditioning) - len(values) :]
        conditioning.append(worst)
        return values

    return oracle.OraclePlant(
        case["r"],
        case["eta_dim"],
        lambda x, eta: evaluated(case["f"], x, eta),
        lambda x, eta: evaluated(case["g"], x, eta),
        internal,
        case["dgain"].evaluate(case["params"])[0],
    )


@property_test("Expression", 1200, seeds().map(expression_case), seeds())
def test_expressions_evaluate_as_written(case, rng):
    plant = build(case)
    assert (plant.r, plant.eta_dim, plant.params) == (case["r"], case["eta_dim"], case["params"])
    for _ in range(3):
        xi, eta = rng.uniform(-2, 2, case["r"]), rng.uniform(-2, 2, case["eta_dim"])
        env = environment(case, xi, eta)
        f, g = plant.drift_gain(xi, eta)
        for got, t in ((f, case["f"]), (g, case["g"])):
            value, bound = t.evaluate(env)
            assert close(got, value, bound), (t.text, got, value, bound)
        for got, t in zip(plant.internal(xi, eta), case["p"]):
            value, bound = t.evaluate(env)
            assert close(got, value, bound), (t.text, got, value, bound)
    dgain, bound = case["dgain"].evaluate(case["params"])
    assert close(plant.disturbance_gain, dgain, bound)
    assert pickle.loads(pickle.dumps(plant)) == plant
    # the closed loop, against the oracle run on the evaluator
    steps = int(rng.integers(1, 12))
    yd = rng.uniform(-0.5, 0.5, steps + case["r"])
    d = rng.uniform(-0.1, 0.1, steps)
    x0 = rng.uniform(-0.5, 0.5, case["r"])
    eta0 = rng.uniform(-0.5, 0.5, case["eta_dim"])
    ctrl = CTRL[case["r"]]
    res = sr.simulate(plant, ctrl, steps, yd, x0, eta0, d)
    valid = check_trajectory(res, steps, plant.r, plant.eta_dim)
    p = ctrl.params
    conditioning: list = []
    model = twin(case, conditioning)
    want = oracle.smpc_run(model, model, p["lam"], p["gamma"], p["sigma"], 0.0, None, None, steps, yd, d, x0, eta0)  # fmt: skip
    # Compared up to the first step that is ill-conditioned (each step evaluates f, g for the
    # law and f, g, p for the plant), or beyond |x| or |u| of 1e6 (where the loop cancels f
    # against g u, so both carry the rounding of f).
    per_step = np.array(conditioning).reshape(steps, 5).max(axis=1)
    bad = (per_step > 1e-9) | ~(np.abs(want["x"]).max(axis=1, initial=0.0) < 1e6) | ~(np.abs(want["u"]) < 1e6)
    valid = min(valid, int(np.argmax(bad)) if bad.any() else valid)
    np.testing.assert_allclose(res.x[:valid], want["x"][:valid], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(res.u[:valid], want["u"][:valid], rtol=1e-6, atol=1e-6)
    # a copy with other parameters evaluates with them
    if case["params"]:
        name = sorted(case["params"])[0]
        moved = {**case["params"], name: case["params"][name] + 0.25}
        copy = plant.with_params(**{name: moved[name]})
        xi, eta = rng.uniform(-2, 2, case["r"]), rng.uniform(-2, 2, case["eta_dim"])
        value, bound = case["f"].evaluate(environment(case, xi, eta, moved))
        assert close(copy.drift_gain(xi, eta)[0], value, bound)


#: Equations that are not: syntax errors, unknown names, wrong arity, huge literals.
BAD_SOURCES = [
    "",
    " ",
    "x1 +",
    "(x1",
    "x1)",
    "x9",
    "eta9",
    "foo",
    "sin()",
    "atan2(x1)",
    "min(x1, x2, x1)",
    "1e99999",
    "x1 $ 2",
    "x1 ** 2",
    "2 x1",
    "x1^",
    "-" * 300 + "x1",
    "(" * 250 + "x1" + ")" * 250,
    "+".join(["x1^2"] * 40),
    "x1\x00",
    "é",
    "1/0",
    "log(-1)",
    "sqrt(-1)",
    "pi + e",
    "x1" * 1000,
]


def hostile_expression_case(rng, hostile: frozenset):
    case = expression_case(rng)
    args = dict(
        r=case["r"],
        eta_dim=case["eta_dim"],
        f=case["f"].text,
        g=case["g"].text,
        p=[t.text for t in case["p"]],
        dgain=case["dgain"].text,
        params=dict(case["params"]),
    )
    for name in hostile:
        if name in ("r", "eta_dim"):
            args[name] = pick(rng, [hostile_integer(rng), args[name] + 1, max(args[name] - 1, 0), 33, 10**6])
        elif name in ("f", "g", "dgain"):
            args[name] = pick(rng, [pick(rng, BAD_SOURCES), pick(rng, NOT_NUMBERS), "x1 + k9", "eta1"])
        elif name == "p":
            args[name] = pick(
                rng, [pick(rng, NOT_NUMBERS), ["x1"] * (case["eta_dim"] + 1), [1.0], [pick(rng, BAD_SOURCES)], "x1"]
            )
        else:
            args[name] = pick(
                rng,
                [
                    pick(rng, NOT_NUMBERS[1:]),
                    {1: 1.0},
                    {"x1": 1.0},
                    {"pi": 1.0},
                    {"1a": 1.0},
                    {"": 1.0},
                    {"sin": 1.0},
                    {"k0": hostile_number(rng)},
                    {"a b": 1.0},
                    [("k0", 1.0), ("k0", 2.0)],
                    {f"k{i}": 0.0 for i in range(40)},
                ],
            )
    return args


EXPRESSION_ARGS = ["r", "eta_dim", "f", "g", "p", "dgain", "params"]


@property_test(
    "Expression",
    900,
    seeds(),
    st.lists(st.sampled_from(EXPRESSION_ARGS), min_size=1, max_size=2, unique=True).map(frozenset),
)
def test_expression_with_hostile_arguments_keeps_the_contract(rng, hostile):
    args = hostile_expression_case(rng, hostile)
    # a message may name the equation (f, g, p[i], dgain), a name in it or the parameters
    allowed = set(hostile) | {"Expression", "params", "p", "r", "eta_dim"} | {f"p[{i}]" for i in range(4)}
    if "params" in hostile or "r" in hostile or "eta_dim" in hostile:
        allowed |= {"f", "g", "dgain"}  # an equation that names a parameter or state no longer there
    plant = outcome(lambda: sr.models.Expression(**args), allowed)
    if isinstance(plant, Rejected):
        return
    r, m = plant.r, plant.eta_dim
    if r in CTRL and m < 8:
        res = sr.simulate(plant, CTRL[r], 5)
        check_trajectory(res, 5, r, m)


# ---------------------------------------------------------------------------------------
# PythonPlant


class Boom(Exception):
    """What a failing callable raises (not a TypeError or ValueError: it must reach the
    caller as it is)."""


def callables(rng, r: int, m: int, names: list[str]):
    """``f``, ``g``, ``p`` of a plant: smooth ones, and (sometimes) one that returns a hostile
    value, raises always, or raises on its n-th call or beyond a state bound."""
    a = [gen.uniform(rng, -0.5, 0.5) for _ in range(r)]
    c = gen.uniform(rng, 0.5, 2.0)

    def f(x, eta, params):
        return math.tanh(sum(ai * xi for ai, xi in zip(a, x))) + 0.5 * x[r - 1] + sum(params.values()) * 0.01

    def g(x, eta, params):
        return c + 0.25 * math.sin(x[0])

    def p(x, eta, params):
        return [0.5 * e + 0.1 * math.sin(x[0]) for e in eta]

    funcs = {"f": f, "g": g, "p": p}
    fault = None
    if rng.random() < 0.4:
        which = pick(rng, ["f", "g", "p"] if m else ["f", "g"])
        kind = pick(rng, ["value", "raise", "raise at call", "raise beyond"])
        good = funcs[which]
        if kind == "value":
            bad = pick(
                rng,
                [
                    math.nan,
                    math.inf,
                    None,
                    "0.1",
                    True,
                    1j,
                    [0.1],
                    np.array([0.1, 0.2]),
                    np.float32(0.5),
                    np.array(0.5),
                ],
            )
            if which == "p":
                bad = pick(rng, [[0.1] * (m + 1), [], ["0.1"] * m, None, 0.5, [math.nan] * m, np.zeros(m)])
            funcs[which] = lambda x, eta, params, bad=bad: bad
        elif kind == "raise":

            def raising(x, eta, params):
                raise Boom(which)

            funcs[which] = raising
        elif kind == "raise at call":
            calls = {"n": int(rng.integers(1, 20)), "made": 0}

            def raising_at(x, eta, params, good=good):
                calls["made"] += 1
                if calls["made"] == calls["n"]:
                    raise Boom(f"{which} at call {calls['n']}")
                return good(x, eta, params)

            funcs[which] = raising_at
            funcs["calls"] = calls
        else:
            # Raises beyond a state bound: while the run is live, or (with the divergence
            # threshold below the bound, in the test) never, since stopped runs are not evaluated.
            bound = gen.uniform(rng, 0.1, 10.0)
            funcs["bound"] = bound

            def raising_beyond(x, eta, params, good=good):
                if max(abs(v) for v in x) > bound:
                    raise Boom(f"{which} beyond {bound}")
                return good(x, eta, params)

            funcs[which] = raising_beyond
        fault = (which, kind)
    return funcs, fault


def python_plant_case(rng):
    r, m = int(rng.integers(1, 4)), int(rng.integers(0, 3))
    params = {f"k{i}": gen.uniform(rng, -1, 1) for i in range(int(rng.integers(0, 3)))}
    funcs, fault = callables(rng, r, m, list(params))
    dgain = pick(rng, [1.0, gen.uniform(rng, -2, 2), lambda params: 0.5])
    args = dict(r=r, eta_dim=m, f=funcs["f"], g=funcs["g"], p=funcs["p"] if m else None, dgain=dgain, params=params)
    return args, funcs, fault


def call_outcome(call, fault):
    """Runs ``call`` on a plant with ``fault``: a callable's exception reaches the caller as it
    is; a hostile return value is an ArgumentTypeError or ParameterError naming the callable, or
    (NaN, inf) a diverged run."""
    try:
        return call()
    except Boom:
        assert fault is not None and fault[1].startswith("raise"), f"Boom from a plant with fault {fault}"
        return Rejected(None)
    except (TypeError, ValueError) as exc:
        assert fault is not None and fault[1] == "value", f"{type(exc).__name__} without a hostile value: {exc}"
        assert isinstance(exc, (sr.ArgumentTypeError, sr.SmpcError)), f"{type(exc).__name__}: {exc}"
        assert f"PythonPlant.{fault[0]}" in str(exc) or "PythonPlant.p" in str(exc), exc
        return Rejected(exc)


@property_test("PythonPlant", 1600, seeds().map(python_plant_case), seeds())
def test_python_plants_run_as_their_callables_say(case, rng):
    args, funcs, fault = case
    plant = sr.models.PythonPlant(**args)
    r, m = args["r"], args["eta_dim"]
    steps = int(rng.integers(1, 10))
    yd = rng.uniform(-0.5, 0.5, steps + r)
    x0 = rng.uniform(-0.5, 0.5, r)
    eta0 = rng.uniform(-0.5, 0.5, m)
    ctrl = CTRL[r]
    res = call_outcome(lambda: sr.simulate(plant, ctrl, steps, yd, x0, eta0, 0.01), fault)
    if not isinstance(res, Rejected):
        valid = check_trajectory(res, steps, r, m)
        if fault is None:
            # the oracle, on the same callables
            params = args["params"]
            dgain = args["dgain"](params) if callable(args["dgain"]) else args["dgain"]
            twin = oracle.OraclePlant(
                r, m, lambda x, e: funcs["f"](x, e, params), lambda x, e: funcs["g"](x, e, params),
                lambda x, e: funcs["p"](x, e, params), dgain,
            )  # fmt: skip
            p = ctrl.params
            want = oracle.smpc_run(twin, twin, p["lam"], p["gamma"], p["sigma"], 0.0, None, None, steps, yd, np.full(steps, 0.01), x0, eta0)  # fmt: skip
            big = np.flatnonzero(~((np.abs(want["x"]).max(axis=1) < 1e6) & (np.abs(want["u"]) < 1e6)))
            valid = min(valid, int(big[0]) if big.size else valid)
            np.testing.assert_allclose(res.u[:valid], want["u"][:valid], rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(res.x[:valid], want["x"][:valid], rtol=1e-9, atol=1e-12)
    # point evaluations and a copy, each with the same contract
    call_outcome(lambda: plant.drift_gain(x0, eta0), fault)
    if m:
        call_outcome(lambda: plant.internal(x0, eta0), fault)
    if rng.random() < 0.1:  # a study calls Python from a worker thread: ~70 us a call, so few of them
        mc = call_outcome(lambda: sr.monte_carlo(plant, ctrl, steps, 2, yd, x0, eta0, 0.01, record=[1]), fault)
        if not isinstance(mc, Rejected) and fault is None:
            np.testing.assert_array_equal(mc.trajectories[1].u, res.u)
    # no exception is left behind: a good plant with the same shape runs, and so does this
    # one's copy when its fault was a single failing call
    good = sr.models.PythonPlant(r, m, f=lambda x, e, q: 0.5 * x[r - 1], g=lambda x, e, q: 1.0, p=(lambda x, e, q: [0.0] * m) if m else None)  # fmt: skip
    check_trajectory(sr.simulate(good, ctrl, 3), 3, r, m)
    if fault is not None and fault[1] == "raise at call" and funcs["calls"]["made"] >= funcs["calls"]["n"]:
        again = sr.simulate(plant.with_params(), ctrl, steps, yd, x0, eta0, 0.01)
        check_trajectory(again, steps, r, m)
    if "bound" in funcs:
        # With the divergence threshold below the state bound where a callable raises, the run
        # stops at the threshold and the callable is never called beyond it: not for a run
        # that stopped, not for the spare lanes of a batch (defect 8 of issue #16).
        threshold = funcs["bound"] / 2
        stopped = sr.simulate(plant, ctrl, steps, yd, x0, eta0, 0.01, divergence_threshold=threshold)
        check_trajectory(stopped, steps, r, m)
        study = sr.monte_carlo(plant, ctrl, steps, 3, yd, x0, eta0, 0.01, divergence_threshold=threshold, record=[2])
        np.testing.assert_array_equal(study.trajectories[2].u, stopped.u)
        assert study.metrics["diverged_at"][2] == (-1 if stopped.diverged_at is None else stopped.diverged_at)


PYTHON_PLANT_ARGS = ["r", "eta_dim", "f", "g", "p", "dgain", "params"]


@property_test(
    "PythonPlant",
    600,
    seeds(),
    st.lists(st.sampled_from(PYTHON_PLANT_ARGS), min_size=1, max_size=2, unique=True).map(frozenset),
)
def test_python_plant_with_hostile_arguments_keeps_the_contract(rng, hostile):
    args, _, _ = python_plant_case(rng)
    for name in hostile:
        if name in ("r", "eta_dim"):
            args[name] = pick(rng, [hostile_integer(rng), 33, 10**9, 0])
        elif name in ("f", "g", "p"):
            args[name] = pick(rng, [*NOT_NUMBERS[:-1], "x1", sr.models.ShipCourse()])
        elif name == "dgain":
            args[name] = pick(rng, [hostile_number(rng), "1.0", lambda params: "x"])
        else:
            args[name] = pick(rng, [*NOT_NUMBERS[1:], {1: 1.0}, {"k": "1"}, {"k": True}, {"k": 10**400}, {f"k{i}": 0.0 for i in range(40)}])  # fmt: skip
    allowed = set(hostile) | {"PythonPlant", "params", "r", "eta_dim", "p", "dgain"}
    plant = outcome(lambda: sr.models.PythonPlant(**args), allowed)
    if isinstance(plant, Rejected) or plant.r not in CTRL:
        return
    try:
        res = sr.simulate(plant, CTRL[plant.r], 3)
    except Boom:
        pass  # a faulty callable of the case (see callables()): its exception, as it is
    except (TypeError, ValueError) as exc:
        assert isinstance(exc, (sr.ArgumentTypeError, sr.SmpcError)), f"{type(exc).__name__}: {exc}"
        assert "PythonPlant" in str(exc) or "dgain" in str(exc), exc
    else:
        check_trajectory(res, 3, plant.r, plant.eta_dim)
