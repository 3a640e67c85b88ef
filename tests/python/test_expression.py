"""User-defined expression plants, any relative degree, and surface_from_poles."""

import math

import numpy as np
import pytest
from oracle import OraclePlant, smpc_run

import smpc_rs as sr

SHIP_EQ = dict(
    f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
    g="ts^2*K/T",
    dgain="-ts^2*K/T",
    params={"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0},
)


def ship_expression():
    return sr.models.Expression(2, 0, **SHIP_EQ)


# (expression plant, oracle twin, lam, x0, eta0) for r = 1, 3, 4, each with internal dynamics
def r1():
    e = sr.models.Expression(
        1, 1, f="a*x1 + 0.2*tanh(eta1)", g="1 + 0.1*cos(x1)", p=["0.5*eta1 + 0.1*sin(x1)"], params={"a": 0.8}
    )
    o = OraclePlant(
        1,
        1,
        lambda x, h: 0.8 * x[0] + 0.2 * math.tanh(h[0]),
        lambda x, h: 1 + 0.1 * math.cos(x[0]),
        lambda x, h: [0.5 * h[0] + 0.1 * math.sin(x[0])],
        1.0,
    )
    return e, o, [], [0.3], [0.1]


def r3():
    e = sr.models.Expression(
        3,
        1,
        f="0.3*sin(x1) + 0.2*x3 + b*eta1",
        g="2 + 0.5*sin(x2)",
        p=["0.6*eta1 + 0.1*x2"],
        dgain="0.5",
        params={"b": 0.1},
    )
    o = OraclePlant(
        3,
        1,
        lambda x, h: 0.3 * math.sin(x[0]) + 0.2 * x[2] + 0.1 * h[0],
        lambda x, h: 2 + 0.5 * math.sin(x[1]),
        lambda x, h: [0.6 * h[0] + 0.1 * x[1]],
        0.5,
    )
    return e, o, sr.surface_from_poles([0.5, 0.4]), [0.1, 0.05, 0.0], [0.2]


def r4():
    e = sr.models.Expression(
        4,
        2,
        f="x4 - 0.5*x3 + 0.1*atan(x1) - 0.05*eta2^2",
        g="1.5 + 0.2*tanh(x4)",
        p=["0.5*eta1 + 0.1*x1*x2", "-0.3*eta2 + 0.2*eta1"],
        params={},
    )
    o = OraclePlant(
        4,
        2,
        lambda x, h: x[3] - 0.5 * x[2] + 0.1 * math.atan(x[0]) - 0.05 * h[1] ** 2,
        lambda x, h: 1.5 + 0.2 * math.tanh(x[3]),
        lambda x, h: [0.5 * h[0] + 0.1 * x[0] * x[1], -0.3 * h[1] + 0.2 * h[0]],
        1.0,
    )
    return e, o, sr.surface_from_poles([0.5, 0.3 + 0.2j, 0.3 - 0.2j]), [0.1, 0.0, -0.05, 0.02], [0.1, -0.1]


@pytest.mark.parametrize("make", [r1, r3, r4], ids=["r1", "r3", "r4"])
def test_any_relative_degree_against_the_oracle(make):
    plant, twin, lam, x0, eta0 = make()
    steps = 200
    yd = 0.1 * np.sin(0.07 * np.arange(steps + plant.r))
    d = 0.02 * np.cos(0.3 * np.arange(steps))
    ctrl = sr.SMPC(lam=lam, gamma=0.4, sigma=0.3, weight=0.01)
    res = sr.simulate(plant, ctrl, steps, yd, x0, eta0, d)
    want = smpc_run(twin, twin, lam, 0.4, 0.3, 0.01, None, None, steps, yd, d, x0, eta0)
    assert not res.diverged and res.x.shape == (steps, plant.r) and res.eta.shape == (steps, plant.eta_dim)
    for key in ("y", "u", "s", "x", "eta"):
        np.testing.assert_allclose(getattr(res, key), want[key], rtol=1e-9, atol=1e-12, err_msg=key)
    # and the sliding recursion (16) holds for r = 1, 3, 4 too (weight 0, exact model)
    exact = sr.simulate(plant, sr.SMPC(lam=lam, gamma=0.4, sigma=0.3), steps, yd, x0, eta0, d)
    w = plant.disturbance_gain * d
    np.testing.assert_allclose(exact.s[1:], -0.4 * exact.s[:-1] - 0.3 * exact.s_bar[:-1] + w[:-1], atol=1e-12)


def test_expression_copy_of_the_ship_gives_the_same_runs():
    ship, expr = sr.models.ShipCourse(), ship_expression()
    assert expr.r == 2 and expr.eta_dim == 0 and expr.params == ship.params
    assert expr.disturbance_gain == pytest.approx(ship.disturbance_gain, rel=1e-15)
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
    k = np.arange(2002)
    yd = 0.1 * np.sin(2 * np.pi * k * 0.1 / 60)
    a = sr.simulate(expr, ctrl, 2000, yd, [-0.05, 0.0], None, 0.05)
    b = sr.simulate(ship, ctrl, 2000, yd, [-0.05, 0.0], None, 0.05)
    # The built-in evaluates (26) with fused multiply-adds (and the law's factor -1/g once
    # per run, as its gain is constant); the expression plainly: the same runs to rounding,
    # which this paper-exact loop (rudder ~1e4 at first) amplifies to ~1e-11.
    for key in ("y", "u", "s", "x"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=1e-9, atol=1e-12, err_msg=key)
    kw = dict(
        steps=500,
        runs=40,
        x0=[-0.05, 0.0],
        disturbance=sr.disturbance.Gaussian(0.05, 0.01),
        uncertainty={"K": 0.1, "T": sr.uncertainty.Normal(0.05)},
        seed=4,
        record=[7],
    )
    ma, mb = sr.monte_carlo(expr, ctrl, **kw), sr.monte_carlo(ship, ctrl, **kw)
    np.testing.assert_array_equal(ma.params["K"], mb.params["K"])
    np.testing.assert_allclose(ma.metrics["rms_error"], mb.metrics["rms_error"], rtol=1e-9)
    # the drawn parameters reach the expression plant: run 7 is simulate of the drawn plant
    drawn = expr.with_params(**{n: float(ma.params[n][7]) for n in expr.params})
    again = sr.simulate(
        drawn, ctrl, 500, 0.0, [-0.05, 0.0], None, ma.trajectories[7].d, model=expr, divergence_threshold=1e6
    )
    np.testing.assert_array_equal(again.u, ma.trajectories[7].u)
    sw = sr.sweep(expr, ctrl, grid={"uncertainty.K": [0.0, 0.2]}, runs=8, steps=100, x0=[-0.05, 0.0])
    assert np.all(sw.results[0].params["K"] == 0.063) and sw.results[1].params["K"].std() > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(f="x1 + y"), r'f = "x1 \+ y": at position 5: unknown name "y" \(known: x1\.\.x2, parameters a, pi, e\)'),
        (dict(g="sin(x1, x2)"), r'g = "sin\(x1, x2\)": at position 0: sin takes 1 argument, got 2'),
        (dict(g="hypot(x1, x2)"), r'g = "hypot\(x1, x2\)": at position 0: unknown function "hypot"'),
        (dict(f="x1 * (x2 + 1"), r"at position 12: expected '\)', found the end of the expression"),
        (dict(f="x1 ** 2"), r"at position 4: expected a number, a name or '\(', found '\*'"),
        (dict(f="x1 # 2"), r"at position 3: unexpected character '#'"),
        (dict(f="x3"), r'unknown name "x3"'),
        (dict(dgain="x1"), r'dgain = "x1": at position 0: unknown name "x1" \(known: no state variables, parameters a'),
        (dict(p=["x1"]), r"p has length 1, but one expression per internal state \(eta_dim = 0\)"),
        (dict(params={"x1": 1.0}), r'params must be keyed by identifiers other than pi, e .*, got "x1"'),
        (dict(params={"pi": 1.0}), r'params must be keyed by identifiers other than pi, e .*, got "pi"'),
        (dict(params={"a": math.nan}), r"Expression\.a must be a finite number, got NaN"),
        (dict(r=0), r"r must be an integer >= 1, got 0"),
    ],
)
def test_expression_errors(kwargs, message):
    args = dict(r=2, eta_dim=0, f="a*x1", g="1", params={"a": 1.0})
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        sr.models.Expression(**args)


def test_long_expressions_are_excerpted_in_errors():
    src = "x1 + " * 40 + "y"
    with pytest.raises(ValueError) as info:
        sr.models.Expression(2, 0, f=src, g="1")
    msg = str(info.value)
    assert f'at position {len(src) - 1}: unknown name "y"' in msg and len(msg) < 300 and "..." in msg


def test_expression_type_errors_and_with_params():
    with pytest.raises(TypeError, match="Expression.f must be a string, got int"):
        sr.models.Expression(2, 0, f=1, g="1")
    with pytest.raises(TypeError, match="Expression.p must be a sequence of strings"):
        sr.models.Expression(2, 1, f="x1", g="1", p="eta1")
    e = ship_expression()
    with pytest.raises(TypeError, match="Expression has no parameter 'Q'"):
        e.with_params(Q=1.0)
    with pytest.raises(ValueError, match="Expression.K must be a finite number"):
        e.with_params(K=math.inf)
    assert e.with_params(K=0.07) != e and e.with_params(K=0.063) == e
    assert "f='(ts/T - 1)*x1" in repr(e)


def test_surface_from_poles():
    lam = sr.surface_from_poles([0.5, 0.3 + 0.2j, 0.3 - 0.2j])
    roots = np.sort_complex(np.roots([1.0, *lam[::-1]]))
    np.testing.assert_allclose(roots, np.sort_complex(np.array([0.3 - 0.2j, 0.3 + 0.2j, 0.5])), atol=1e-12)
    ctrl = sr.SMPC(lam=lam)
    np.testing.assert_allclose(
        sorted(abs(complex(*z)) for z in ctrl.surface_roots()),
        sorted([0.5, abs(0.3 + 0.2j), abs(0.3 + 0.2j)]),
        atol=1e-12,
    )
    assert sr.surface_from_poles([]) == [] and sr.surface_from_poles([0.5]) == [-0.5]
    with pytest.raises(ValueError, match=r"poles\[0\] = \(1\.2\+0j\) has \|z\| = 1\.2"):
        sr.surface_from_poles([1.2])
    with pytest.raises(ValueError, match="has no complex-conjugate partner"):
        sr.surface_from_poles([0.3 + 0.2j])
    with pytest.raises(TypeError, match=r"poles\[0\] must be a real or complex number, got str"):
        sr.surface_from_poles(["0.5"])


def test_let_names_that_double_at_every_entry_are_evaluated_once_each():
    # Each entry reads the one before twice: written out, a29 would be 2^29 copies of x1
    # (it was refused beyond 10^6 characters). As slots, each is one multiplication.
    let = {"a0": "x1"}
    for i in range(1, 30):
        let[f"a{i}"] = f"a{i - 1}*a{i - 1}"
    plant = sr.models.Expression(1, 0, "a29", "1", let=let)
    x = 1.0 + 1e-9
    want = x
    for _ in range(29):
        want = want * want  # the same IEEE operations in the same order: the same bits
    assert plant.drift_gain([x], [])[0] == want
    # A name used a thousand times, and the names in p and g too.
    product = sr.models.Expression(1, 1, "*".join(["a3"] * 1000), "1 + a1", p=["0.5*eta1 + a2"], let=let)
    a = [x]
    for _ in range(3):
        a.append(a[-1] * a[-1])
    f = a[3]
    for _ in range(999):
        f = f * a[3]
    assert product.drift_gain([x], [0.25]) == (f, 1 + a[1])
    assert product.internal([x], [0.25]) == [0.5 * 0.25 + a[2]]
    with pytest.raises(sr.ParameterError, match=r"Expression.let must be at most 128 names"):
        sr.models.Expression(1, 0, "a0", "1", let={f"a{i}": "x1" for i in range(129)})
