"""StateSpace plants: the derived normal form against hand derivations and independent
computations (NumPy iterations of the update map, finite differences, scipy's solve_ivp),
the closed loop against the paper's ShipCourse, and every bad input's message
(docs/theory.md, section 12)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import smpc_rs as sr
from smpc_rs.models import StateSpace

SHIP = dict(T=114.64, K=0.063, alpha=30.0)
TS = 0.1


def ship_ode(method: str = "euler", **kw) -> StateSpace:
    """The paper's (25), T psi'' + psi' + alpha psi'^3 = K (delta - d), as its user writes it."""
    return StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
        ts=kw.pop("ts", TS),
        params=kw.pop("params", SHIP),
        method=method,
        **kw,
    )


def ship_with_gear(Tr: float = 2.5) -> StateSpace:
    """The ship with a first-order steering gear T_r delta' = u - delta: r = 3."""
    return StateSpace(
        ("psi", "r", "delta"),
        "psi",
        rhs=("r", "(K*(delta - d) - r - alpha*r^3)/T", "(u - delta)/Tr"),
        ts=TS,
        params={**SHIP, "Tr": Tr},
        method="euler",
    )


def states(rng: np.random.Generator, n: int, count: int = 20) -> np.ndarray:
    return rng.normal(0.0, 0.3, (count, n))


# ---------------------------------------------------------------------------------------
# The ship: the ODE (25) written by a user is the paper's (26)


def test_ship_ode_derives_the_papers_normal_form():
    ss, paper = ship_ode(), sr.models.ShipCourse(ts=TS, **SHIP)
    assert ss.r == 2 and ss.n == 2 and ss.eta_dim == 2
    rng = np.random.default_rng(1)
    for psi, r in states(rng, 2):
        xi = ss.xi_from_state([psi, r])
        # The paper's coordinates: x1 = psi(k), x2 = psi(k+1) = psi + ts r (forward difference).
        np.testing.assert_allclose(xi, paper.xi_from_heading(psi, r), rtol=1e-15, atol=1e-17)
        f, g = ss.drift_gain(xi, [psi, r])
        f_paper, g_paper = paper.drift_gain(xi)
        assert f == pytest.approx(f_paper, rel=1e-13, abs=1e-15)
        assert g == pytest.approx(g_paper, rel=1e-14)
    assert ss.disturbance_gain == pytest.approx(paper.disturbance_gain, rel=1e-14)
    nf = ss.normal_form()
    assert nf.r == 2 and nf.matched
    assert "K" in nf.g and "T" in nf.g


def test_the_normal_form_as_an_expression_is_eq_26():
    expr = ship_ode().normal_form().expression()
    paper = sr.models.ShipCourse(ts=TS, **SHIP)
    rng = np.random.default_rng(2)
    for xi in rng.normal(0.0, 0.3, (20, 2)):
        np.testing.assert_allclose(expr.drift_gain(xi), paper.drift_gain(xi), rtol=1e-12, atol=1e-15)
    assert expr.disturbance_gain == pytest.approx(paper.disturbance_gain, rel=1e-14)
    with pytest.raises(sr.MismatchError, match="internal dynamics"):
        StateSpace(("a", "b"), "a", rhs=("-a + u", "-b + a"), ts=0.1).normal_form().expression()


def paper_controller(**kw) -> sr.SMPC:
    return sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.5, **kw)


@pytest.mark.parametrize("bounded", [False, True])
def test_ship_ode_with_euler_runs_the_same_closed_loop_as_ship_course(bounded):
    ss, paper = ship_ode("euler"), sr.models.ShipCourse(ts=TS, **SHIP)
    ctrl = paper_controller(**(dict(u_min=-0.6, u_max=0.6) if bounded else {}))
    x0 = [-0.05, 0.001]
    ref = 0.1 * np.sin(2 * np.pi * np.arange(2010) / 500.0)
    a = sr.simulate(ss, ctrl, 2000, reference=ref, x0=x0, disturbance=0.05)
    b = sr.simulate(paper, ctrl, 2000, reference=ref, x0=paper.xi_from_heading(*x0), disturbance=0.05)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-11)
    # The truth is kept in the user's coordinates: heading and yaw rate.
    assert a.state_names == ("psi", "r")
    np.testing.assert_array_equal(a.state[:, 0], a.y)
    np.testing.assert_allclose(a.state[:, 1], (b.x[:, 1] - b.x[:, 0]) / TS, rtol=0, atol=1e-8)
    assert a.ts == TS


def test_ship_ode_in_monte_carlo_matches_simulate_of_each_drawn_plant():
    ss = ship_ode("euler")
    ctrl = paper_controller(u_min=-0.6, u_max=0.6)
    mc = sr.monte_carlo(
        ss,
        ctrl,
        steps=600,
        runs=5,
        reference=0.2,
        x0=[0.0, 0.0],
        x0_spread=[0.01, 0.0],
        uncertainty={"K": 0.2, "T": 0.1},
        disturbance=0.02,
        record=range(5),
        seed=3,
    )
    for run in range(5):
        drawn = {name: float(mc.params[name][run]) for name in ("K", "T")}
        traj = mc.trajectories[run]
        x0 = traj.state[0]
        assert abs(x0[0]) <= 0.01 and x0[1] == 0.0
        # xi(0) follows the spread state: xi = xi(x(0)).
        np.testing.assert_array_equal(traj.x[0], ss.xi_from_state(x0))
        again = sr.simulate(ss.with_params(**drawn), ctrl, 600, reference=0.2, x0=x0, disturbance=0.02, model=ss)
        np.testing.assert_array_equal(again.u, traj.u)
        np.testing.assert_array_equal(again.state, traj.state)


# ---------------------------------------------------------------------------------------
# Relative degrees 1, 2, 3, continuous and discrete


def test_relative_degree_one_continuous():
    p = StateSpace(("v",), "v", rhs=("-c*v^2 + b*u + d",), ts=0.5, params={"c": 0.1, "b": 2.0})
    assert p.r == 1
    nf = p.normal_form()
    for v in (-1.0, 0.0, 0.7):
        # y(k+1) = v + ts v' by one forward difference.
        assert p.xi_from_state([v]) == [v]
        f, g = p.drift_gain([v], [v])
        assert f == pytest.approx(v + 0.5 * (-0.1 * v * v), rel=1e-15, abs=1e-16)
        assert g == pytest.approx(0.5 * 2.0, rel=1e-15)
    assert nf.matched and p.disturbance_gain == pytest.approx(0.5)


def test_relative_degree_three_with_the_steering_gear():
    p = ship_with_gear(Tr=2.5)
    assert p.r == 3 and p.n == 3
    T, K, a, Tr, ts = SHIP["T"], SHIP["K"], SHIP["alpha"], 2.5, TS
    rng = np.random.default_rng(4)
    for psi, r, delta in states(rng, 3):
        # Derivatives by hand: y' = r, y'' = (K delta - r - a r^3)/T,
        # y''' = (K delta' - r' (1 + 3 a r^2))/T with delta' = (u - delta)/Tr.
        y1 = r
        y2 = (K * delta - r - a * r**3) / T
        y3_u0 = (K * (-delta / Tr) - y2 * (1 + 3 * a * r**2)) / T
        xi = [psi, psi + ts * y1, psi + 2 * ts * y1 + ts**2 * y2]
        np.testing.assert_allclose(p.xi_from_state([psi, r, delta]), xi, rtol=1e-13, atol=1e-16)
        f, g = p.drift_gain(xi, [psi, r, delta])
        assert f == pytest.approx(psi + 3 * ts * y1 + 3 * ts**2 * y2 + ts**3 * y3_u0, rel=1e-12, abs=1e-15)
        assert g == pytest.approx(ts**3 * K / (T * Tr), rel=1e-13)
    # d enters with delta, one derivative before u: unmatched.
    assert not p.normal_form().matched and p.disturbance_gain == 0.0


def iterate(update, x, u_first, steps):
    """y(k) .. y(k+steps) of a discrete map in plain Python: u(k) = u_first, later inputs 0."""
    ys, x = [x[0]], list(x)
    for j in range(steps):
        x = update(x, u_first if j == 0 else 0.0)
        ys.append(x[0])
    return ys


DISCRETE = [
    # (states, update as text, the same in Python, params, r)
    (("x1",), ("a*x1 + b*sin(x1) + u",), lambda x, u: [0.8 * x[0] + 0.1 * math.sin(x[0]) + u], {"a": 0.8, "b": 0.1}, 1),
    (
        ("th", "om"),
        ("th + ts*om", "om + ts*(-sin(th) + u)"),
        lambda x, u: [x[0] + 0.05 * x[1], x[1] + 0.05 * (-math.sin(x[0]) + u)],
        {"ts": 0.05},
        2,
    ),
    (
        ("p", "q", "s"),
        ("q", "s + 0.1*p^2", "0.5*s - 0.2*q + 2*u"),
        lambda x, u: [x[1], x[2] + 0.1 * x[0] ** 2, 0.5 * x[2] - 0.2 * x[1] + 2 * u],
        {},
        3,
    ),
]


@pytest.mark.parametrize("names,update,python,params,r", DISCRETE)
def test_discrete_relative_degree_and_exact_normal_form(names, update, python, params, r):
    p = StateSpace(names, names[0], update=update, ts=0.05, params=params)
    assert p.r == r
    rng = np.random.default_rng(5)
    for x in states(rng, len(names)):
        ys0 = iterate(python, x, 0.0, r)
        ys1 = iterate(python, x, 1.0, r)
        np.testing.assert_allclose(p.xi_from_state(x), ys0[:r], rtol=1e-12, atol=1e-14)
        f, g = p.drift_gain(ys0[:r], x)
        # f = y(k+r) at u = 0 and g its change per unit u(k) (affine: exact).
        assert f == pytest.approx(ys0[r], rel=1e-12, abs=1e-14)
        assert g == pytest.approx(ys1[r] - ys0[r], rel=1e-10, abs=1e-12)


def test_semi_implicit_euler_reaches_the_angle_in_one_step():
    # A simulator's update: the velocity first, then the angle with the new velocity.
    # u reaches the angle in one step, so r = 1 (forward differences of the ODE say 2).
    p = StateSpace(
        ("th", "om"),
        "th",
        update=("th + ts*(om + ts*(u - g0/l*sin(th)))", "om + ts*(u - g0/l*sin(th))"),
        ts=0.02,
        params={"ts": 0.02, "g0": 9.81, "l": 1.0},
    )
    assert p.r == 1
    f, g = p.drift_gain([0.3], [0.3, 0.1])
    assert g == pytest.approx(0.02**2)
    assert f == pytest.approx(0.3 + 0.02 * (0.1 + 0.02 * (-9.81 * math.sin(0.3))), rel=1e-14)


def test_discrete_closed_loop_tracks_exactly_with_an_exact_model():
    # An exact discrete normal form: with gamma = 0 and no disturbance, s = 0 from k = 1 on.
    names, update, _, params, _ = DISCRETE[2]
    p = StateSpace(names, "p", update=update, ts=1.0, params=params)
    ctrl = sr.SMPC(lam=[0.25, -0.5], gamma=0.0, sigma=0.0)
    res = sr.simulate(p, ctrl, 60, reference=0.3, x0=[0.1, -0.2, 0.05])
    assert np.all(np.abs(res.s[1:]) < 1e-12)
    assert abs(res.y[-1] - 0.3) < 1e-9


# ---------------------------------------------------------------------------------------
# Integration of the true plant


def pendulum(method: str, substeps=None) -> StateSpace:
    return StateSpace(
        ("th", "om"),
        "th",
        rhs=("om", "-g0/l*sin(th) - c*om + u/(m*l^2)"),
        let=None,
        ts=0.05,
        params={"g0": 9.81, "l": 0.8, "c": 0.3, "m": 1.2},
        method=method,
        substeps=substeps,
    )


@pytest.mark.parametrize("substeps,bound", [(None, 2e-7), (16, 3e-10)])
def test_rk4_truth_against_solve_ivp_sample_by_sample(substeps, bound):
    # Local error of RK4 ~ h^5: with the default 4 substeps of 12.5 ms about 1e-7 here,
    # 4^5 times less with 16.
    p = pendulum("rk4", substeps)
    ctrl = sr.SMPC(lam=[-0.8], gamma=0.2, sigma=0.3, u_min=-8.0, u_max=8.0)
    res = sr.simulate(p, ctrl, 300, reference=0.5, x0=[-0.4, 0.0], disturbance=0.0)
    params = p.params

    def rhs(_t, x, u):
        return [
            x[1],
            -params["g0"] / params["l"] * math.sin(x[0]) - params["c"] * x[1] + u / (params["m"] * params["l"] ** 2),
        ]

    worst = 0.0
    for k in range(299):
        sol = solve_ivp(rhs, (0.0, 0.05), res.state[k], args=(res.u[k],), rtol=1e-12, atol=1e-14, method="DOP853")
        worst = max(worst, float(np.max(np.abs(sol.y[:, -1] - res.state[k + 1]))))
    assert worst < bound
    assert res.y[-1] == pytest.approx(0.5, abs=1e-3)


def test_rk4_error_falls_with_the_fourth_power_of_the_step():
    params = {"g0": 9.81, "l": 0.8, "c": 0.3, "m": 1.2}

    def one_sample(substeps: int) -> np.ndarray:
        p = pendulum("rk4", substeps)
        # An open loop: a reaching law with zero gains is u = 0 (no model-based term needed).
        ctrl = sr.SMPC(lam=[-0.8], gamma=0.0, sigma=0.0, u_min=0.0, u_max=0.0)
        return sr.simulate(p, ctrl, 2, x0=[1.0, 0.0]).state[1]

    def exact() -> np.ndarray:
        def rhs(_t, x):
            return [x[1], -params["g0"] / params["l"] * math.sin(x[0]) - params["c"] * x[1]]

        return solve_ivp(rhs, (0.0, 0.05), [1.0, 0.0], rtol=1e-13, atol=1e-15, method="DOP853").y[:, -1]

    truth = exact()
    e1, e2 = (np.max(np.abs(one_sample(s) - truth)) for s in (1, 2))
    # Local error O(h^5): halving h divides it by about 32.
    assert 16 < e1 / e2 < 64


def test_euler_substeps_are_steps_of_ts_over_substeps():
    p = pendulum("euler", substeps=3)
    ctrl = sr.SMPC(lam=[-0.8], gamma=0.0, sigma=0.0, u_min=0.0, u_max=0.0)
    x1 = sr.simulate(p, ctrl, 2, x0=[1.0, 0.5]).state[1]
    x = np.array([1.0, 0.5])
    for _ in range(3):
        x = x + (0.05 / 3) * np.array(p.dynamics(x))
    np.testing.assert_allclose(x1, x, rtol=1e-15)


# ---------------------------------------------------------------------------------------
# Names, let, pickling


def test_let_names_intermediate_values():
    with_let = StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "(K*(u - d) - damping)/T"),
        let=[("cube", "r^3"), ("damping", "r + alpha*cube")],
        ts=TS,
        params=SHIP,
        method="euler",
    )
    plain = ship_ode("euler")
    rng = np.random.default_rng(6)
    for x in states(rng, 2):
        np.testing.assert_allclose(with_let.dynamics(x, 0.3, 0.1), plain.dynamics(x, 0.3, 0.1), rtol=1e-15)
        np.testing.assert_allclose(
            with_let.drift_gain(with_let.xi_from_state(x), x), plain.drift_gain(plain.xi_from_state(x), x), rtol=1e-13
        )


def test_sympy_expressions_are_the_same_model_as_their_text():
    import sympy

    psi, r, u, d, T, K, alpha = sympy.symbols("psi r u d T K alpha", real=True)
    damping = r + alpha * r**3
    written = StateSpace(
        ("psi", "r"),
        psi,
        rhs=(r, (K * (u - d) - damping) / T),
        ts=TS,
        params=SHIP,
        method="euler",
    )
    text = ship_ode("euler")
    assert written.normal_form().f == text.normal_form().f and written.normal_form().g == text.normal_form().g
    ctrl = paper_controller()
    a = sr.simulate(written, ctrl, 300, reference=0.1, x0=[0.0, 0.0], disturbance=0.01)
    b = sr.simulate(text, ctrl, 300, reference=0.1, x0=[0.0, 0.0], disturbance=0.01)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.state, b.state)
    # let values, the output, pi and functions too, mixed with text; repr shows the text,
    # pickle keeps it.
    mixed = StateSpace(
        ("psi", "r"),
        sympy.sin(psi),
        rhs=("r", (K * u - sympy.Symbol("damp")) / T),
        let={"damp": damping + sympy.pi * sympy.Abs(r) / 1000},
        ts=TS,
        params=SHIP,
    )
    assert "let={'damp': 'alpha*r^3 + r + pi*abs(r)/1000'}" in repr(mixed) and "'sin(psi)'" in repr(mixed)
    x = [0.2, -0.01]
    damp = x[1] + SHIP["alpha"] * x[1] ** 3 + math.pi * abs(x[1]) / 1000
    assert mixed.dynamics(x, 0.3) == pytest.approx([x[1], (SHIP["K"] * 0.3 - damp) / SHIP["T"]], rel=1e-15)
    again = pickle.loads(pickle.dumps(mixed))
    assert repr(again) == repr(mixed) and str(again.normal_form()) == str(mixed.normal_form())
    # What the language cannot write is refused with the argument's name.
    with pytest.raises(sr.SmpcError, match=r"StateSpace.rhs\[0\] contains gamma\(\.\.\.\)"):
        StateSpace(("x",), "x", rhs=(sympy.gamma(sympy.Symbol("x")) + u,), ts=TS)
    with pytest.raises(sr.ArgumentTypeError, match=r"StateSpace.rhs\[0\].*a str, or a SymPy expression"):
        StateSpace(("x",), "x", rhs=(1.5,), ts=TS)


def test_pickle_copy_and_with_params_keep_the_model():
    p = ship_ode("rk4", substeps=2)
    q = pickle.loads(pickle.dumps(p))
    assert q == p and q.params == p.params and repr(q) == repr(p)
    k = p.with_params(K=0.07)
    assert k.params["K"] == 0.07 and k.r == 2
    xi = k.xi_from_state([0.1, 0.01])
    assert k.drift_gain(xi, [0.1, 0.01])[1] == pytest.approx(TS**2 * 0.07 / SHIP["T"], rel=1e-14)


# ---------------------------------------------------------------------------------------
# Bad input: each message names the argument


@pytest.mark.parametrize(
    "kwargs,error,message",
    [
        (dict(rhs=("a", "u"), update=("a", "b")), sr.ParameterError, "either rhs .* or update"),
        (dict(), sr.ParameterError, "either rhs .* or update.*neither"),
        (dict(rhs=("b",)), sr.ParameterError, r"StateSpace.rhs must have one expression per state \(2: a, b\), got 1"),
        (dict(rhs=("b", "u + q")), sr.ExpressionError, 'unknown name "q"'),
        (dict(rhs=("b", "u + (a")), sr.ExpressionError, "rhs\\[1\\]"),
        (dict(rhs=("b", "-b"), output="a"), sr.SmpcError, "input never reaches the output"),
        (dict(rhs=("b", "u"), output="a + u"), sr.ExpressionError, 'output .* unknown name "u" here'),
        (dict(rhs=("b", "u"), ts=0.0), sr.ParameterError, "StateSpace.ts must be a finite number > 0"),
        (dict(rhs=("b", "u"), method="rk45"), sr.ParameterError, "StateSpace.method must be one of 'rk4', 'euler'"),
        (dict(rhs=("b", "u"), substeps=0), sr.ParameterError, "StateSpace.substeps"),
        # found by test_properties_statespace.py: 2**64 was pyo3's OverflowError, 10**7 a minute per sample
        (
            dict(rhs=("b", "u"), substeps=2**64),
            sr.ParameterError,
            r"StateSpace.substeps must be an integer in \[1, 10000\]",
        ),
        (dict(rhs=("b", "u"), substeps=10_001), sr.ParameterError, r"in \[1, 10000\], got 10001"),
        # ts^2 = 1e600 has no double: was an ExpressionError about an unknown name "inf" in f
        (
            dict(rhs=("b", "u"), ts=1e300),
            sr.ParameterError,
            "beyond the double range .* ts or a parameter is too large",
        ),
        (dict(update=("b", "u"), method="euler"), sr.ParameterError, "for continuous models"),
        (dict(rhs=("b", "u"), params={"a": 1.0}), sr.ParameterError, "used twice"),
        (dict(rhs=("b", "u"), params={"u": 1.0}), sr.ParameterError, "may not be 'u'"),
        (dict(rhs=("b", "u"), params={"k": math.nan}), sr.ParameterError, "StateSpace.k"),
        (dict(rhs=("b", "w"), let={"w": "v + 1", "v": "a"}), sr.ParameterError, "reads 'v', which is defined after it"),
        (dict(rhs=("b", "w"), let={"w": "w + 1"}), sr.ParameterError, "by this entry itself"),
        (dict(rhs=("b", "u"), let={"sin": "a"}), sr.ParameterError, "may not be 'sin'"),
    ],
)
def test_bad_models_name_the_problem(kwargs, error, message):
    args = dict(output="a", ts=0.1)
    args.update(kwargs)
    output = args.pop("output")
    with pytest.raises(error, match=message):
        StateSpace(("a", "b"), output, **args)


def test_bad_states():
    with pytest.raises(sr.ParameterError, match="at least one state"):
        StateSpace((), "a", rhs=(), ts=0.1)
    with pytest.raises(sr.ParameterError, match="used twice"):
        StateSpace(("a", "a"), "a", rhs=("u", "a"), ts=0.1)
    with pytest.raises(sr.ParameterError, match="identifier"):
        StateSpace(("a b",), "a", rhs=("u",), ts=0.1)
    with pytest.raises(sr.ArgumentTypeError, match="StateSpace.states"):
        StateSpace("ab", "a", rhs=("u",), ts=0.1)


def test_an_equation_that_is_just_the_input_derives():
    # Found by test_properties_statespace.py: x(k+1) = u made the derivation's u = 0 a Python
    # int (AttributeError: 'int' object has no attribute 'xreplace').
    chain = StateSpace(("a", "b"), "a", update=("b", "u"), ts=0.1)
    form = chain.normal_form()
    assert (form.r, form.xi, form.f, form.g) == (2, ("a", "b"), "0", "1")
    one = StateSpace(("a",), "a", update=("u",), ts=0.1)
    res = sr.simulate(one, sr.SMPC(lam=[], gamma=0.0, sigma=0.0), 5, reference=0.3, x0=[0.0])
    np.testing.assert_array_equal(res.y[1:], 0.3)  # y(k+1) = u(k): the exact law reaches it in one step


def test_a_state_space_x0_is_named_x0():
    # Found by test_properties_statespace.py: the engine holds x(0) as its eta(0), and its
    # errors named eta0 and eta0_spread.
    ss = ship_ode()
    ctrl = paper_controller()
    for call in (
        lambda: sr.simulate(ss, ctrl, 3, x0=[0.0, math.inf]),
        lambda: sr.monte_carlo(ss, ctrl, 3, 2, x0=[math.nan, 0.0]),
    ):
        with pytest.raises(sr.ParameterError, match="x0 must be finite, but entry") as info:
            call()
        assert info.value.name == "x0"
    with pytest.raises(sr.ParameterError, match=r"x0_spread has length 1, but one half-width per state \(2\)"):
        sr.monte_carlo(ss, ctrl, 3, 2, x0_spread=[0.1])
    with pytest.raises(sr.ParameterError, match="x0_spread must be finite half-widths >= 0") as info:
        sr.monte_carlo(ss, ctrl, 3, 2, x0_spread=[0.1, -1.0])
    assert info.value.name == "x0_spread"


def test_expression_errors_show_the_users_text_and_position():
    with pytest.raises(sr.ExpressionError) as info:
        StateSpace(("psi", "r"), "psi", rhs=("r", "(K*(u - d) - r - alfa*r^3)/T"), ts=0.1, params=SHIP)
    err = info.value
    assert err.expression == "(K*(u - d) - r - alfa*r^3)/T"
    assert err.expression[err.position :].startswith("alfa")


def test_bad_runs_name_the_argument():
    ss = ship_ode()
    ctrl = paper_controller()
    with pytest.raises(sr.ParameterError, match=r"x0 must have one value per state \(2: psi, r\), got 3"):
        sr.simulate(ss, ctrl, 10, x0=[0.0, 0.0, 0.0])
    with pytest.raises(sr.ParameterError, match="eta0 is for normal-form plants"):
        sr.simulate(ss, ctrl, 10, eta0=[0.0, 0.0])
    no_d = StateSpace(("a", "b"), "a", rhs=("b", "u"), ts=0.1)
    with pytest.raises(sr.MismatchError, match="do not read d"):
        sr.simulate(no_d, ctrl, 10, disturbance=0.1)
    assert sr.simulate(no_d, ctrl, 10, disturbance=0.0).steps == 10
    with pytest.raises(sr.MismatchError, match="channels other than the matched one"):
        sr.monte_carlo(ss, ctrl, 10, 2, disturbance=sr.disturbance.Constant(0.1, channel=("x", 1)))
    with pytest.raises(sr.MismatchError, match="model must have the plant's shape"):
        sr.simulate(ss, ctrl, 10, model=sr.models.ShipCourse())
    with pytest.raises(sr.MismatchError):
        ss.internal([0.0, 0.0], [0.0, 0.0])


# ---------------------------------------------------------------------------------------
# Zero dynamics


def test_zero_dynamics_of_a_linear_plant_are_its_transfer_function_zeros():
    from scipy.signal import ss2zpk

    # (s - 1) / ((s + 1)(s + 2)(s + 3)) in controllable canonical form: a zero at +1.
    p = StateSpace(
        ("x1", "x2", "x3"),
        "-x1 + x2",
        rhs=("x2", "x3", "-6*x1 - 11*x2 - 6*x3 + u"),
        ts=0.1,
    )
    assert p.r == 2
    zd = sr.analysis.zero_dynamics(p, [0.0, 0.0, 0.0])
    A = np.array([[0, 1, 0], [0, 0, 1], [-6, -11, -6.0]])
    zeros, _, _ = ss2zpk(A, [[0], [0], [1.0]], [[-1.0, 1.0, 0.0]], [[0.0]])
    np.testing.assert_allclose(np.sort(zd.eigenvalues.real), np.sort(zeros.real), atol=1e-12)
    assert zd.continuous and not zd.stable and zd.u_eq == 0.0
    np.testing.assert_allclose(zd.discrete, 1.0 + 0.1 * zd.eigenvalues)


@pytest.mark.parametrize("a,stable", [(0.5, False), (-2.0, True)])
def test_zero_dynamics_of_a_nonlinear_plant_by_hand(a, stable):
    # y = x1 held at 0 forces x2 = 0; what is left is x3' = a x3 + b x1 = a x3: the zero is a.
    p = StateSpace(
        ("x1", "x2", "x3"),
        "x1",
        rhs=("x2", "-sin(x1) + x3 + u", "a*x3 + b*x1"),
        ts=0.05,
        params={"a": a, "b": 0.7},
    )
    zd = sr.analysis.zero_dynamics(p, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(zd.eigenvalues, [a], atol=1e-12)
    assert zd.stable == stable
    # Off the origin: x1 = 0.2 held needs x3 = -b x1 / a and u = sin(x1) - x3 (linearised there).
    x = [0.2, 0.0, -0.7 * 0.2 / a]
    zd = sr.analysis.zero_dynamics(p, x)
    assert zd.u_eq == pytest.approx(math.sin(0.2) - x[2], rel=1e-12)
    np.testing.assert_allclose(zd.eigenvalues, [a], atol=1e-9)
    with pytest.raises(sr.ParameterError, match="not an equilibrium"):
        sr.analysis.zero_dynamics(p, [0.2, 0.1, 0.0])
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    found = zero_dynamics_warnings(lambda: sr.simulate(p, ctrl, 5, x0=[0.0, 0.0, 0.0]))
    assert len(found) == (0 if stable else 1)
    if found:
        assert "zero dynamics are unstable (zero 0.5" in str(found[0].message)
        assert found[0].filename == __file__, "the warning points at the caller"
    # bind judges the model's origin (simulate's default start), for every controller and batch.
    smc = sr.ReachingLawSMC(lam=[-0.5], q=5.0, eps=0.01, ts=0.05)
    for bind in (lambda: ctrl.bind(p), lambda: ctrl.bind(p, batch=4), lambda: smc.bind(p)):
        found = zero_dynamics_warnings(bind)
        assert len(found) == (0 if stable else 1)
        if found:
            assert str(found[0].message).startswith(
                "the model's origin (simulate's default start) is an equilibrium whose zero dynamics are unstable"
            )
            assert found[0].filename == __file__, "the warning points at bind's caller"


def zero_dynamics_warnings(call) -> list:
    """The ``ZeroDynamicsWarning``s that ``call()`` gives."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    return [w for w in caught if issubclass(w.category, sr.analysis.ZeroDynamicsWarning)]


def test_bind_warns_only_where_the_origin_is_an_equilibrium_with_unstable_zero_dynamics():
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    # Normal form: eta(k+1) = c eta + ... at the origin, the zero c (NonMinimumPhase's p).
    assert sr.analysis.zero_dynamics(sr.models.NonMinimumPhase(c=1.1), [0.0, 0.0, 0.0]).eigenvalues == [
        pytest.approx(1.1)
    ]
    (found,) = zero_dynamics_warnings(lambda: ctrl.bind(sr.models.NonMinimumPhase(c=1.1)))
    assert "zero 1.1" in str(found.message)
    assert zero_dynamics_warnings(lambda: ctrl.bind(sr.models.NonMinimumPhase(c=0.9))) == []
    assert zero_dynamics_warnings(lambda: ctrl.bind(sr.models.InternalBenchmark())) == []
    assert zero_dynamics_warnings(lambda: ctrl.bind(sr.models.ShipCourse())) == []  # r = n
    # x3' = 0.5 x3 + 1: the origin is no equilibrium for any u (u reaches x2 only): not judged.
    shifted = StateSpace(("x1", "x2", "x3"), "x1", rhs=("x2", "x3 + u", "0.5*x3 + 1"), ts=0.05)
    with pytest.raises(sr.ParameterError, match="not an equilibrium"):
        sr.analysis.zero_dynamics(shifted, [0.0, 0.0, 0.0])
    assert zero_dynamics_warnings(lambda: ctrl.bind(shifted)) == []
    # The law bound despite the warning is the law simulate runs: its first input from one start.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.analysis.ZeroDynamicsWarning)
        law = ctrl.bind(sr.models.NonMinimumPhase(c=1.1))
        run = sr.simulate(sr.models.NonMinimumPhase(c=1.1), ctrl, 1, reference=0.05, x0=[0.01, 0.02], eta0=[-0.01])
    assert law.step([0.01, 0.02], [-0.01], reference=0.05) == run.u[0]


def test_zero_dynamics_of_discrete_and_normal_form_plants():
    p = StateSpace(
        ("x1", "x2", "x3"), "x1", update=("x2", "0.5*x1 + x3 + u", "c*x3 + 0.3*x1"), ts=1.0, params={"c": 0.9}
    )
    zd = sr.analysis.zero_dynamics(p, [0.0, 0.0, 0.0])
    assert not zd.continuous and zd.stable
    np.testing.assert_allclose(zd.eigenvalues, [0.9], atol=1e-12)
    # Normal form: the eigenvalues of dp/deta (InternalBenchmark: c1 and c3 at the origin).
    zd = sr.analysis.zero_dynamics(sr.models.InternalBenchmark(), [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.sort(zd.eigenvalues.real), [0.4, 0.5], atol=1e-8)
    zd = sr.analysis.zero_dynamics(sr.models.NonMinimumPhase(c=1.1), [0.0, 0.0, 0.0])
    assert not zd.stable
    np.testing.assert_allclose(zd.eigenvalues, [1.1], atol=1e-8)
    with pytest.raises(sr.ParameterError, match="x_eq must be"):
        sr.analysis.zero_dynamics(sr.models.NonMinimumPhase(), [0.0, 0.0])


# ---------------------------------------------------------------------------------------
# Sweeps, the TOML sweep file and the distributed helpers take a StateSpace plant


def test_sweep_of_a_state_space_plant_is_monte_carlo_at_each_point():
    ss = ship_ode("euler")
    ctrl = paper_controller(u_min=-0.6, u_max=0.6)
    common = dict(reference=0.1, x0=[0.0, 0.0], disturbance=0.02, seed=4)
    sw = sr.sweep(ss, ctrl, {"gamma": [0.0, 0.3]}, runs=3, steps=400, uncertainty={"K": 0.1}, **common)
    for i, gamma in enumerate([0.0, 0.3]):
        mc = sr.monte_carlo(ss, sr.SMPC(**{**ctrl.params, "gamma": gamma}), 400, 3, uncertainty={"K": 0.1}, **common)
        np.testing.assert_array_equal(sw.results[i].metrics["rms_error"], mc.metrics["rms_error"])


def test_a_toml_sweep_file_takes_a_state_space_plant(tmp_path):
    from smpc_rs.apps.config import load_sweep

    path = tmp_path / "ode.toml"
    path.write_text(
        """
plant = "StateSpace"
[plant_params]
states = ["psi", "r"]
output = "psi"
rhs = ["r", "(K*(u - d) - r - alpha*r^3)/T"]
ts = 0.1
method = "euler"
[plant_params.params]
T = 114.64
K = 0.063
alpha = 30.0
[controller]
lam = [-0.9]
gamma = 0.0
sigma = 0.5
[study]
steps = 300
runs = 2
x0 = [0.0, 0.0]
reference = 0.1
[uncertainty]
K = 0.1
[grid]
sigma = [0.0, 0.5]
"""
    )
    kwargs = load_sweep(path)
    assert kwargs["plant"] == ship_ode("euler")
    sw = sr.sweep(**kwargs)
    assert len(sw.results) == 2 and all(np.all(np.isfinite(r.metrics["rms_error"])) for r in sw.results)


def test_sweep_distributed_on_a_thread_pool_equals_sweep():
    from concurrent.futures import ThreadPoolExecutor

    from smpc_rs.distributed import sweep_distributed

    ss = ship_ode("rk4")
    ctrl = paper_controller(u_min=-0.6, u_max=0.6)
    args = dict(runs=4, steps=300, uncertainty={"T": 0.1}, reference=0.1, x0=[0.0, 0.0], seed=9)
    local = sr.sweep(ss, ctrl, {"sigma": [0.0, 0.5]}, **args)
    with ThreadPoolExecutor(2) as pool:
        spread = sweep_distributed(pool, ss, ctrl, {"sigma": [0.0, 0.5]}, **args)
    for a, b in zip(local.results, spread.results):
        np.testing.assert_array_equal(a.metrics["rms_error"], b.metrics["rms_error"])


# ---------------------------------------------------------------------------------------
# The step API takes the model's state


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_step_api_fed_the_states_equals_simulate(method):
    ss = ship_ode(method)
    ctrl = paper_controller(u_min=-0.6, u_max=0.6, du_max=0.01)
    ref = 0.2 * np.sin(2 * np.pi * np.arange(310) / 200.0)
    res = sr.simulate(ss, ctrl, 300, reference=ref, x0=[0.05, 0.0], disturbance=0.02)
    law = ctrl.bind(ss)
    batch = ctrl.bind(ss, batch=3)
    for k in range(300):
        u = law.step(res.state[k], reference=ref[k : k + 3])
        assert u == res.u[k], k
        us = batch.step(np.tile(res.state[k], (3, 1)), reference=ref[None, k : k + 3])  # one shared preview
        np.testing.assert_array_equal(us, np.full(3, res.u[k]))
    assert law.last["s"] == res.s[-1]


def test_step_api_with_a_state_space_model_names_the_state():
    ss = ship_ode()
    law = paper_controller().bind(ss)
    with pytest.raises(sr.SmpcError, match=r"x has length 3, but the law has 1 lane\(s\) of 2 states"):
        law.step([0.0, 0.0, 0.0])
    with pytest.raises(sr.MismatchError, match="steps with its state alone"):
        law.step([0.0, 0.0], eta=[0.0, 0.0])
    with pytest.raises(sr.SmpcError, match="x"):
        law.step([math.nan, 0.0])
    assert law.k == 0  # nothing taken
    batch = paper_controller().bind(ss, batch=2)
    with pytest.raises(ValueError, match=r"x must be an array of shape \(2, 2\)"):
        batch.step(np.zeros((2, 3)))


# ---------------------------------------------------------------------------------------
# Expression takes let= too


def test_expression_let_names_intermediate_values():
    plain = sr.models.Expression(
        2, 0, f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3", g="ts^2*K/T", params={"ts": 0.1, **SHIP}
    )
    named = sr.models.Expression(
        2,
        0,
        f="(a - 1)*x1 + (2 - a)*x2 - alpha/(T*ts)*dx^3",
        g="ts^2*K/T",
        params={"ts": 0.1, **SHIP},
        let={"a": "ts/T", "dx": "x2 - x1"},
    )
    rng = np.random.default_rng(7)
    for xi in rng.normal(0.0, 0.3, (10, 2)):
        assert named.drift_gain(xi) == plain.drift_gain(xi)
    again = pickle.loads(pickle.dumps(named))
    assert again == named and "let={'a': 'ts/T', 'dx': 'x2 - x1'}" in repr(named)
    with pytest.raises(sr.ExpressionError) as info:
        sr.models.Expression(2, 0, f="x1 + dy", g="1", let={"dx": "x2 - x1"})
    assert info.value.expression == "x1 + dy" and info.value.position == 5
    with pytest.raises(sr.ExpressionError, match="let\\['b'\\]"):
        sr.models.Expression(2, 0, f="b", g="1", let={"b": "c + 1", "c": "x1"})
    with pytest.raises(sr.ParameterError, match="Expression.let\\['x1'\\]"):
        sr.models.Expression(2, 0, f="x1", g="1", let={"x1": "x2"})


def test_time_metrics_of_a_state_space_plant_are_in_its_ts():
    # settling_time and iae count in the plant's sampling period, as for ShipCourse's ts.
    ss, paper = ship_ode("euler"), sr.models.ShipCourse(ts=TS, **SHIP)
    # The quick start's course change: a 20 s surface, rudder stops at 35 deg (settles).
    rudder = math.radians(35.0)
    ctrl = sr.SMPC(lam=sr.surface_from_poles([math.exp(-TS / 20.0)]), gamma=0.0, sigma=0.5, u_min=-rudder, u_max=rudder)
    a = sr.monte_carlo(ss, ctrl, 3000, 1, reference=math.radians(10.0), x0=[0.0, 0.0])
    b = sr.monte_carlo(paper, ctrl, 3000, 1, reference=math.radians(10.0), x0=[0.0, 0.0])
    assert a.metrics["settling_time"][0] == b.metrics["settling_time"][0]
    assert 30.0 < a.metrics["settling_time"][0] < 200.0
    assert a.metrics["iae"][0] == pytest.approx(b.metrics["iae"][0], rel=1e-9)
