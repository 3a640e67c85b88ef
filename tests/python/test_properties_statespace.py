"""Property suite of ``models.StateSpace`` (issue #25, the entry points of #21): generated
discrete and continuous plants whose ``dynamics``, ``xi_from_state``, ``drift_gain`` and
recorded states equal a plain Python evaluation (and integration) of the equations as
written, and whose closed loop under SMPC equals the oracle law on that evaluator; the ship
of (25) as an ODE with random ``K``, ``T``, ``alpha``, ``ts`` equals ``ShipCourse``; zero
dynamics of plants with known zeros; ``Expression(let=)`` against the same equations with
the names substituted; and hostile constructor, method and study arguments keep the
contract with the package's own error classes (``hostile.outcome(own=True)``)."""

from __future__ import annotations

import math

import numpy as np
import oracle
import strategies as gen
from hostile import (
    NOT_NUMBERS,
    Rejected,
    check_trajectory,
    hostile_array,
    hostile_integer,
    hostile_number,
    in_layout,
    outcome,
    pick,
    property_test,
    seeds,
)
from hypothesis import strategies as st

import smpc_rs as sr

SS = sr.models.StateSpace
ENTRY = "models.StateSpace (normal_form, xi_from_state, dynamics, with_params, zero_dynamics, studies)"
FUNCS = {"sin": math.sin, "cos": math.cos, "tanh": math.tanh, "atan": math.atan, "abs": abs, "exp": math.exp}


def py(source: str, env: dict) -> float:
    """``source`` in the expression language, evaluated by Python (``^`` is ``**``)."""
    return float(eval(source.replace("^", "**"), {"__builtins__": {}}, {**FUNCS, **env}))  # noqa: S307


def number(rng) -> str:
    return f"({float(np.round(rng.uniform(-0.5, 0.5), int(rng.integers(1, 4))))!r})"


def term(rng, states: list[str], coefficient: str, linear: bool = False) -> str:
    """A bounded nonlinear term of the states (or a linear one)."""
    a, b = pick(rng, states), pick(rng, states)
    if linear:
        return f"{coefficient}*{a}"
    return pick(
        rng,
        [
            f"{coefficient}*{a}",
            f"{coefficient}*sin({a})",
            f"{coefficient}*tanh({a}*{b})",
            f"{coefficient}*({a})^2/(1 + ({b})^2)",
            f"{coefficient}*atan({a} - {b})",
        ],
    )


def structure(seed: int, linear: bool = False) -> dict:
    """A plant's equations: a chain ``x_i -> x_(i+1)`` (``i < r``, with a bounded term of
    ``x_1``), the input (gain ``b0 + tanh/4``) and the disturbance (gain ``kd``, or none) on
    ``x_r``, and ``n - r`` contracting internal states; discrete (``update``) or continuous
    (``rhs``, rk4 or Euler with 1-4 substeps); some names ``let``. Every coefficient is a
    parameter (``c0``, ``c1``, ...; drawn again by ``instance``)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3 if linear else 4))
    r = int(rng.integers(1, n + 1))
    states = [pick(rng, ["x", "q", "v", "w"]) + str(i + 1) for i in range(n)]
    params: dict[str, float] = {"b0": 1.0}

    def coefficient() -> str:
        name = f"c{len(params) - 1}"
        params[name] = 0.0
        return name

    discrete = rng.random() < 0.5
    lets: dict[str, str] = {}
    if rng.random() < 0.3 and not linear:
        lets["m1"] = term(rng, states, coefficient())
        if rng.random() < 0.5:
            lets["m2"] = f"m1 + {term(rng, states, coefficient())}"
    phi_terms = [term(rng, states, coefficient(), linear) for _ in range(int(rng.integers(1, 4)))] + list(lets)
    gain = "b0" if linear else f"(b0 + 0.25*tanh({pick(rng, states)}))"
    kd = coefficient() if rng.random() < 0.7 else None
    equations = []
    for i in range(n):
        if i < r - 1:
            equations.append(f"{states[i + 1]} + {term(rng, [states[0]], coefficient(), linear)}")
        elif i == r - 1:
            equations.append(" + ".join(phi_terms) + f" + {gain}*u" + (f" + {kd}*d" if kd else ""))
        else:
            equations.append((f"0.5*{states[i]}" if discrete else f"-0.5*{states[i]}") + f" + 0.1*sin({states[0]})")
    return dict(
        states=states,
        output=states[0],
        equations=equations,
        discrete=discrete,
        params=params,
        let=lets,
        ts=pick(rng, [0.1, 0.05, gen.uniform(rng, 0.01, 0.2)]),
        method=pick(rng, ["rk4", "euler"]),
        substeps=pick(rng, [None, 1, 2, int(rng.integers(1, 5))]),
        r=r,
        reads_d=kd is not None,
    )


#: Structures built once (SymPy derives each in 50-400 ms); cases draw their coefficients.
STRUCTURES = 40
_BUILT: dict = {}


def instance(rng) -> tuple[dict, object]:
    """A plant of one of the ``STRUCTURES`` with coefficients drawn in [-0.5, 0.5] and
    ``b0`` in [0.5, 2] (``with_params``), and its case."""
    seed = int(rng.integers(STRUCTURES))
    case = structure(seed)
    case["params"] = {
        k: gen.uniform(rng, 0.5, 2.0) if k == "b0" else gen.uniform(rng, -0.5, 0.5) for k in case["params"]
    }
    if seed not in _BUILT:
        _BUILT[seed] = build(structure(seed))
    return case, _BUILT[seed].with_params(**case["params"])


def build(case: dict, **changes):
    kw = dict(ts=case["ts"], params=case["params"], let=case["let"] or None)
    if case["discrete"]:
        kw["update"] = case["equations"]
    else:
        kw.update(rhs=case["equations"], method=case["method"], substeps=case["substeps"])
    kw.update(changes)
    return SS(case["states"], case["output"], **kw)


def env_of(case: dict, x, u: float, d: float) -> dict:
    env = dict(zip(case["states"], map(float, x)))
    env.update(case["params"], u=float(u), d=float(d))
    for name, src in case["let"].items():
        env[name] = py(src, env)
    return env


def rates(case: dict, x, u: float, d: float) -> list[float]:
    env = env_of(case, x, u, d)
    return [py(src, env) for src in case["equations"]]


def advance(case: dict, x, u: float, d: float) -> np.ndarray:
    """One sample of the plant as written: the update, or the integrator over ``ts``."""
    x = np.asarray(x, dtype=float)
    if case["discrete"]:
        return np.array(rates(case, x, u, d))
    m = case["substeps"] or (4 if case["method"] == "rk4" else 1)
    h = case["ts"] / m
    F = lambda z: np.array(rates(case, z, u, d))  # noqa: E731
    for _ in range(m):
        if case["method"] == "euler":
            x = x + h * F(x)
        else:
            k1 = F(x)
            k2 = F(x + h / 2 * k1)
            k3 = F(x + h / 2 * k2)
            k4 = F(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def free_outputs(case: dict, x, count: int) -> list[float]:
    """``y(k), .., y(k + count - 1)`` of a discrete plant with ``u = d = 0``."""
    out, x = [], np.asarray(x, dtype=float)
    for _ in range(count):
        out.append(float(x[0]))
        x = advance(case, x, 0.0, 0.0)
    return out


CTRL = {1: sr.SMPC(lam=[]), 2: sr.SMPC(lam=[-0.5]), 3: sr.SMPC(lam=[0.06, -0.5])}


@property_test(ENTRY, 450, seeds())
def test_generated_plants_evaluate_and_run_as_written(rng):
    case, plant = instance(rng)
    n, r = len(case["states"]), case["r"]
    assert (plant.n, plant.states, plant.discrete, plant.params) == (n, tuple(case["states"]), case["discrete"], case["params"])  # fmt: skip
    if case["discrete"]:
        assert plant.r == r and plant.normal_form().r == r
    for _ in range(2):
        x, u, d = rng.uniform(-1, 1, n), gen.uniform(rng, -1, 1), gen.uniform(rng, -1, 1)
        np.testing.assert_allclose(
            plant.dynamics(in_layout(rng, x), u, d), rates(case, x, u, d), rtol=1e-12, atol=1e-14
        )
        if case["discrete"]:
            xi = free_outputs(case, x, r)
            np.testing.assert_allclose(plant.xi_from_state(x), xi, rtol=1e-12, atol=1e-14)
            # f + g u is y(k + r), u applied at step k (it reaches only x_r)
            f, g = plant.drift_gain(xi, x)
            want_f = reach(case, x, 0.0)
            assert math.isclose(f, want_f, rel_tol=1e-10, abs_tol=1e-12), (f, want_f)
            assert math.isclose(g, reach(case, x, 1.0) - want_f, rel_tol=1e-9, abs_tol=1e-12)
    steps = int(rng.integers(1, 10))
    yd = rng.uniform(-0.3, 0.3, steps + plant.r)
    # a plant whose equations never read d refuses a non-zero disturbance (documented)
    dist = rng.uniform(-0.1, 0.1, steps) * case["reads_d"]
    x0 = rng.uniform(-0.3, 0.3, n)
    ctrl = CTRL[plant.r]
    res = sr.simulate(plant, ctrl, steps, yd, in_layout(rng, x0), None, dist)
    valid = check_trajectory(res, steps, plant.r, n)
    assert res.state.shape == (steps, n) and res.state_names == tuple(case["states"])
    np.testing.assert_array_equal(res.state[0], x0)
    for k in range(valid - 1):
        want = advance(case, res.state[k], res.u[k], dist[k])
        np.testing.assert_allclose(res.state[k + 1], want, rtol=1e-10, atol=1e-12)
    if case["discrete"]:
        # the law on the plant's own equations, evaluated by Python: the oracle law
        p = ctrl.params
        model = oracle.OraclePlant(
            r, n, lambda xi, eta: reach(case, eta, 0.0), lambda xi, eta: reach(case, eta, 1.0) - reach(case, eta, 0.0),
            None, None,
        )  # fmt: skip
        law = oracle.SmpcLaw(model, p["lam"], p["gamma"], p["sigma"], 0.0, None, None)
        x = x0
        for k in range(valid):
            u, _, _ = law.step(free_outputs(case, x, r), list(x), list(yd[k : k + r + 1]))
            assert math.isclose(res.u[k], u, rel_tol=1e-7, abs_tol=1e-9), (k, res.u[k], u)
            x = advance(case, x, res.u[k], dist[k])
    if rng.random() < 0.25:
        mc = sr.monte_carlo(plant, ctrl, steps, 2, yd, x0, None, dist, record=[0], threads=1)
        np.testing.assert_array_equal(mc.trajectories[0].u, res.u)
        np.testing.assert_array_equal(mc.trajectories[0].state, res.state)


def reach(case: dict, x, u: float) -> float:
    """``y(k + r)`` of a discrete plant from state ``x`` with ``u`` applied at the step where it
    first reaches the output (``u`` enters only ``x_r``, so that is step ``k``), ``d = 0``."""
    x = advance(case, x, u, 0.0)
    return free_outputs(case, x, case["r"])[-1]


# ---------------------------------------------------------------------------------------
# The ship of (25) as an ODE is ShipCourse

SHIP_EQ = {
    "plain": dict(rhs=("r", "(K*(u - d) - r - alpha*r^3)/T")),
    "let": dict(rhs=("r", "(torque - r - drag)/T"), let={"torque": "K*(u - d)", "drag": "alpha*r^3"}),
}
_SHIPS: dict = {}


def ship_ode(ts: float, form: str):
    if (ts, form) not in _SHIPS:
        _SHIPS[ts, form] = SS(
            ("psi", "r"), "psi", ts=ts, params={"T": 114.64, "K": 0.063, "alpha": 30.0}, method="euler", **SHIP_EQ[form]
        )
    return _SHIPS[ts, form]


@property_test(ENTRY, 400, seeds())
def test_the_ship_as_an_ode_is_ship_course(rng):
    ts = pick(rng, [0.1, 0.5, 1.0])
    T, K, alpha = gen.uniform(rng, 50, 200), gen.uniform(rng, 0.02, 0.2), pick(rng, [0.0, gen.uniform(rng, 0, 50)])
    ode = ship_ode(ts, pick(rng, sorted(SHIP_EQ))).with_params(T=T, K=K, alpha=alpha)
    assert ode.params == {"T": T, "K": K, "alpha": alpha}
    x = rng.uniform(-0.2, 0.2, 2) * [1, 0.02]
    assert ode.xi_from_state(x) == [x[0], x[0] + ts * x[1]]
    u, d = gen.uniform(rng, -0.6, 0.6), gen.uniform(rng, -0.1, 0.1)
    want = [x[1], (K * (u - d) - x[1] - alpha * x[1] ** 3) / T]
    np.testing.assert_allclose(ode.dynamics(x, u, d), want, rtol=1e-13, atol=1e-17)
    ship = sr.models.ShipCourse(ts=ts, T=T, K=K, alpha=alpha)
    steps = int(rng.integers(1, 40))
    law = gen.law(rng, 2, ts=ts)
    ref, yd = gen.signal(rng, steps + 2, -0.2, 0.2)
    dist, dv = gen.signal(rng, steps, -0.05, 0.05)
    a = sr.simulate(ode, law.controller, steps, ref, x, None, dist, divergence_threshold=1e3)
    b = sr.simulate(ship, law.controller, steps, yd, ode.xi_from_state(x), None, dv, divergence_threshold=1e3)
    assert a.diverged_at == b.diverged_at
    valid = check_trajectory(a, steps, 2, 2)
    scale = 1.0 + np.abs(b.u[:valid]).max(initial=0.0)
    np.testing.assert_allclose(a.u[:valid], b.u[:valid], rtol=1e-8, atol=1e-10 * scale)
    np.testing.assert_allclose(a.x[:valid], b.x[:valid], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(a.state[:valid, 1], (b.x[:valid, 1] - b.x[:valid, 0]) / ts, rtol=1e-6, atol=1e-11)
    # the oracle's ship (eq. (26) as written) under the oracle law
    if law.kind == "smpc":
        want = law.run(ship, ship, steps, yd, dv, ode.xi_from_state(x), [])
        np.testing.assert_allclose(a.u[:valid], want["u"][:valid], rtol=1e-7, atol=1e-9 * scale)


# ---------------------------------------------------------------------------------------
# Zero dynamics with known zeros

_ZD: dict = {}


def zeros_plant(order: int):
    """``(s^2 + c1 s + c0) / (s^3 + a2 s^2 + a1 s + a0)`` (order 3) or ``(s - z) / (s^2 + a s + b)``
    in controllable form: the zeros are the numerator's roots."""
    if order not in _ZD:
        if order == 2:
            _ZD[2] = SS(("x1", "x2"), "x2 - z*x1", rhs=("x2", "-b*x1 - a*x2 + u"), ts=0.01, params=dict(z=1.0, a=3.0, b=2.0))  # fmt: skip
        else:
            _ZD[3] = SS(
                ("x1", "x2", "x3"), "x3 + c1*x2 + c0*x1", rhs=("x2", "x3", "-a0*x1 - a1*x2 - a2*x3 + u"),
                ts=0.01, params=dict(c0=2.0, c1=3.0, a0=1.0, a1=3.0, a2=3.0),
            )  # fmt: skip
    return _ZD[order]


@property_test(ENTRY, 250, seeds())
def test_zero_dynamics_are_the_numerators_roots(rng):
    kind = pick(rng, ["2", "3", "normal form"])
    if kind == "normal form":
        c = gen.uniform(rng, -1.5, 1.5)
        zd = sr.analysis.zero_dynamics(sr.models.NonMinimumPhase(c=c), [0.0, 0.0, 0.0])
        np.testing.assert_allclose(zd.eigenvalues, [c], rtol=1e-6)
        assert zd.stable == (abs(c) < 1) and not zd.continuous
        return
    if kind == "2":
        z = gen.uniform(rng, -3, 3)
        plant = zeros_plant(2).with_params(z=z, a=gen.uniform(rng, 0.5, 4), b=gen.uniform(rng, 0.5, 4))
        want = np.array([z])
    else:
        roots = pick(rng, [rng.uniform(-3, 3, 2), None])
        if roots is None:
            re, im = gen.uniform(rng, -2, 2), gen.uniform(rng, 0.1, 2)
            roots = np.array([complex(re, im), complex(re, -im)])
        c1, c0 = float(-(roots[0] + roots[1]).real), float((roots[0] * roots[1]).real)
        plant = zeros_plant(3).with_params(c0=c0, c1=c1, a2=gen.uniform(rng, 1, 4))
        want = np.roots([1.0, c1, c0])
    x_eq = [0.0] * plant.n
    zd = sr.analysis.zero_dynamics(plant, in_layout(rng, np.array(x_eq)))
    got = np.sort_complex(np.asarray(zd.eigenvalues, dtype=complex))
    np.testing.assert_allclose(got, np.sort_complex(want.astype(complex)), rtol=1e-7, atol=1e-9)
    assert zd.continuous and zd.stable == bool(np.all(want.real < 0))
    np.testing.assert_allclose(zd.discrete, 1.0 + plant.ts * zd.eigenvalues, rtol=1e-12)
    assert zd.u_eq == 0.0


# ---------------------------------------------------------------------------------------
# Hostile constructor arguments

BAD_SOURCES = ["", "x1 +", "(x1", "foo", "u(", "1e99999", "x1 $ 2", "sin()", "é", "x1\x00", "2 x1", "-" * 300 + "x1"]
BAD_NAMES = ["u", "d", "pi", "e", "sin", "exp", "1x", "a b", "", "x-1", "é1", 3, None, b"x"]
ARGS = ["states", "output", "rhs", "update", "ts", "params", "let", "method", "substeps"]


def hostile_args(rng, case: dict, hostile: frozenset) -> dict:
    args = dict(states=list(case["states"]), output=case["output"], ts=case["ts"], params=dict(case["params"]))
    args["let"] = dict(case["let"]) or None
    if case["discrete"]:
        args["update"] = list(case["equations"])
    else:
        args.update(rhs=list(case["equations"]), method=case["method"], substeps=case["substeps"])
    n = len(case["states"])
    for name in hostile:
        if name == "states":
            args[name] = pick(
                rng,
                [
                    [],
                    [pick(rng, BAD_NAMES)] + case["states"][1:],
                    case["states"][:1] * 2 + case["states"][2:],
                    case["states"] + ["extra"],
                    case["states"][:-1],
                    "x1",
                    pick(rng, NOT_NUMBERS),
                    [*case["states"][:-1], *case["params"]][:n] if case["params"] else [None] * n,
                ],
            )
        elif name == "output":
            args[name] = pick(rng, [pick(rng, BAD_SOURCES), pick(rng, NOT_NUMBERS), "u", "d", "0*x1", "k9", "1"])
        elif name in ("rhs", "update"):
            good = args.get(name) or list(case["equations"])
            args[name] = pick(
                rng,
                [
                    good[:-1],
                    good + ["0"],
                    [pick(rng, BAD_SOURCES)] + good[1:],
                    ["0"] * n,
                    "x1",
                    pick(rng, NOT_NUMBERS),
                    [pick(rng, NOT_NUMBERS)] * n,
                    good,  # both rhs and update, or the other kind of model
                ],
            )
        elif name == "ts":
            args[name] = pick(rng, [hostile_number(rng), -0.1, 0.0])
        elif name == "params":
            args[name] = pick(
                rng,
                [
                    {pick(rng, BAD_NAMES): 1.0},
                    {case["states"][0]: 1.0},
                    {"b0": hostile_number(rng)},
                    {"b0": "1"},
                    pick(rng, NOT_NUMBERS[1:]),
                    {f"k{i}": 0.0 for i in range(40)},
                ],
            )
        elif name == "let":
            args[name] = pick(
                rng,
                [
                    {pick(rng, BAD_NAMES): "1"},
                    {case["states"][0]: "1"},
                    {"m1": "m1 + 1"},
                    {"m1": "m2", "m2": "1"},
                    {"m1": pick(rng, BAD_SOURCES)},
                    {"m1": pick(rng, NOT_NUMBERS)},
                    [("m1", "1"), ("m1", "2")],
                    pick(rng, NOT_NUMBERS[1:]),
                ],
            )
        elif name == "method":
            args[name] = pick(rng, ["rk5", "RK4", "", pick(rng, NOT_NUMBERS), "euler"])
        else:
            args[name] = pick(rng, [hostile_integer(rng), 10**7, 2**64])
    return args


@property_test(ENTRY, 1000, seeds().map(lambda rng: structure(int(rng.integers(2**32)), linear=True)), seeds(), st.lists(st.sampled_from(ARGS), min_size=1, max_size=2, unique=True).map(frozenset))  # fmt: skip
def test_hostile_constructor_arguments_keep_the_contract(case, rng, hostile):
    args = hostile_args(rng, case, hostile)
    names = [f"StateSpace.{h}" for h in hostile] + list(hostile)
    # an equation may read a name no longer there; a model may lose its relative degree
    allowed = set(names) | {"rhs", "update", "output", "let", "StateSpace.states", "StateSpace.params"}
    if "params" in hostile:
        allowed.add("StateSpace")  # a parameter's value is named StateSpace.<name>, as ShipCourse.K
    if hostile <= {"ts", "substeps"}:
        allowed = set(names) | {"StateSpace.method", "rhs"}
    states, output = args.pop("states"), args.pop("output")
    plant = outcome(lambda: SS(states, output, **args), allowed, sizes=frozenset({"substeps"}), own=True)
    if isinstance(plant, Rejected):
        return
    assert plant.n == len(states) and plant.ts > 0
    str(plant.normal_form())
    res = outcome(lambda: sr.simulate(plant, CTRL.get(plant.r, CTRL[1]), 3), {"lam", "controller"}, own=True)
    if not isinstance(res, Rejected):
        check_trajectory(res, 3, plant.r, plant.n)


# ---------------------------------------------------------------------------------------
# Hostile method and study arguments


def some_plant(rng):
    """One of the structures as built (a copy per case would cost a ``with_params``)."""
    seed = int(rng.integers(STRUCTURES))
    if seed not in _BUILT:
        _BUILT[seed] = build(structure(seed))
    return _BUILT[seed]


METHODS = ["xi_from_state", "dynamics", "with_params", "simulate", "monte_carlo", "zero_dynamics", "bind"]


@property_test(ENTRY, 600, seeds(), st.sampled_from(METHODS))
def test_hostile_method_arguments_keep_the_contract(rng, method):
    plant = some_plant(rng)
    n, ctrl = plant.n, CTRL[plant.r]
    x = rng.uniform(-0.3, 0.3, n)
    bad_state = pick(rng, [hostile_array(rng, n), hostile_number(rng), np.zeros(n + 1), np.zeros(max(n - 1, 0))])
    if method == "xi_from_state":
        outcome(lambda: plant.xi_from_state(bad_state), {"x"}, own=True)
    elif method == "dynamics":
        which = pick(rng, ["x", "u", "d"])
        args = {"x": x, "u": 0.1, "d": 0.0, which: bad_state if which == "x" else hostile_number(rng)}
        got = outcome(lambda: plant.dynamics(args["x"], args["u"], args["d"]), {which}, own=True)
        if not isinstance(got, Rejected):  # a hostile-looking valid value (+-0, a huge finite one)
            assert len(got) == n
    elif method == "with_params":
        kw = pick(
            rng,
            [
                {"nope": 1.0},
                {plant.states[0]: 1.0},
                *([{sorted(plant.params)[0]: hostile_number(rng)}] if plant.params else []),
            ],
        )
        copy = outcome(lambda: plant.with_params(**kw), {*kw, "params", "with_params"}, own=True)
        if not isinstance(copy, Rejected):
            assert copy.params == {**plant.params, **{k: float(v) for k, v in kw.items()}}
    elif method in ("simulate", "monte_carlo"):
        which = pick(rng, ["x0", "eta0", "x0_spread"] if method == "monte_carlo" else ["x0", "eta0"])
        kw = {which: bad_state if which != "eta0" else pick(rng, [np.zeros(n), [0.0], hostile_array(rng, n)])}
        call = (lambda: sr.simulate(plant, ctrl, 3, **kw)) if method == "simulate" else (lambda: sr.monte_carlo(plant, ctrl, 3, 2, threads=1, **kw))  # fmt: skip
        res = outcome(call, {which}, own=True)
        if not isinstance(res, Rejected) and method == "simulate":
            check_trajectory(res, 3, plant.r, n)
    elif method == "zero_dynamics":
        which = pick(rng, ["x_eq", "u_eq"])
        args = {"x_eq": bad_state if which == "x_eq" else x, "u_eq": hostile_number(rng) if which == "u_eq" else None}
        outcome(lambda: sr.analysis.zero_dynamics(plant, args["x_eq"], args["u_eq"]), {"x_eq", "u_eq"}, own=True)
    else:
        law = ctrl.bind(plant)
        got = outcome(lambda: law.step(bad_state), {"xi", "x"}, own=True)
        if isinstance(got, Rejected):
            assert law.k == 0
        got = law.step(x, reference=0.0)
        assert math.isfinite(got) and law.k == 1
    # a good call still gives its known result afterwards
    np.testing.assert_allclose(plant.dynamics(x, 0.0, 0.0), plant.dynamics(x.tolist()), rtol=0)


# ---------------------------------------------------------------------------------------
# Expression(let=)


def let_case(rng):
    """An Expression whose ``f``, ``g`` read up to 4 ``let`` names built on each other."""
    r = int(rng.integers(1, 4))
    states = [f"x{i + 1}" for i in range(r)]
    params = {"k0": gen.uniform(rng, -1, 1)} if rng.random() < 0.5 else {}
    names = states + list(params)
    lets: dict[str, str] = {}
    for j in range(int(rng.integers(1, 5))):
        lets[f"m{j}"] = term(rng, names, pick(rng, [number(rng), *names]))
        names.append(f"m{j}")
    f = " + ".join(pick(rng, names) for _ in range(int(rng.integers(1, 4))))
    g = f"(1.5 + 0.5*tanh({pick(rng, names)}))"
    return dict(r=r, f=f, g=g, let=lets, params=params)


@property_test("models.Expression(let=)", 1100, seeds().map(let_case), seeds())
def test_expression_let_names_evaluate_as_their_expressions(case, rng):
    plant = sr.models.Expression(case["r"], 0, case["f"], case["g"], params=case["params"], let=case["let"])
    for _ in range(3):
        xi = rng.uniform(-2, 2, case["r"])
        env = {f"x{i + 1}": float(v) for i, v in enumerate(xi)}
        env.update(case["params"])
        for name, src in case["let"].items():
            env[name] = py(src, env)
        f, g = plant.drift_gain(xi, [])
        assert math.isclose(f, py(case["f"], env), rel_tol=1e-12, abs_tol=1e-13)
        assert math.isclose(g, py(case["g"], env), rel_tol=1e-12, abs_tol=1e-13)
    assert sr.models.Expression(**plant._init_args()) == plant


@property_test("models.Expression(let=)", 900, seeds().map(let_case), seeds())
def test_expression_hostile_let_keeps_the_contract(case, rng):
    let = pick(
        rng,
        [
            {pick(rng, BAD_NAMES): "1"},
            {"x1": "1"},
            {"k0": "1"} if case["params"] else {"pi": "1"},
            {"m0": "m0 + 1"},
            {"m0": "m1", "m1": "1"},
            {"m0": pick(rng, BAD_SOURCES)},
            {"m0": pick(rng, NOT_NUMBERS)},
            {"m0": "eta1"},
            {f"a{i}": f"a{i - 1}*a{i - 1}" if i else "x1" for i in range(int(rng.integers(19, 40)))},
            pick(rng, NOT_NUMBERS[1:]),
            {1: "x1"},
        ],
    )
    keys = let if isinstance(let, dict) else {}
    allowed = (
        {"Expression.let", "let", "f", "g"} | {f"let[{k!r}]" for k in keys} | {f"Expression.let[{k!r}]" for k in keys}
    )
    plant = outcome(
        lambda: sr.models.Expression(case["r"], 0, case["f"], case["g"], params=case["params"], let=let),
        allowed,
        own=True,
    )
    if not isinstance(plant, Rejected):
        check_trajectory(sr.simulate(plant, CTRL[case["r"]], 3), 3, case["r"], 0)
