"""PythonPlant: Python callables as the plant, in simulate, monte_carlo and sweep."""

import math

import numpy as np
import pytest

import smpc_rs as sr

EXPR = dict(
    f="0.3*sin(x1) + 0.2*x3 + b*eta1",
    g="2 + 0.5*sin(x2)",
    p=["0.6*eta1 + 0.1*x2"],
    dgain="0.5*b/0.1",
    params={"b": 0.1},
)


def python_twin():
    return sr.models.PythonPlant(
        3,
        1,
        f=lambda x, eta, p: 0.3 * math.sin(x[0]) + 0.2 * x[2] + p["b"] * eta[0],
        g=lambda x, eta, p: 2 + 0.5 * math.sin(x[1]),
        p=lambda x, eta, p: [0.6 * eta[0] + 0.1 * x[1]],
        dgain=lambda p: 0.5 * p["b"] / 0.1,
        params={"b": 0.1},
    )


LAM = [0.2, -0.9]  # H(z) = (z - 0.5)(z - 0.4)
X0, ETA0 = [0.1, 0.05, 0.0], [0.2]


def test_python_plant_equals_the_expression_plant():
    expr, py = sr.models.Expression(3, 1, **EXPR), python_twin()
    assert py.r == 3 and py.eta_dim == 1 and py.params == {"b": 0.1}
    assert py.disturbance_gain == pytest.approx(expr.disturbance_gain, rel=1e-15)
    ctrl = sr.SMPC(lam=LAM, gamma=0.4, sigma=0.3)
    yd = 0.1 * np.sin(0.07 * np.arange(203))
    a = sr.simulate(py, ctrl, 200, yd, X0, ETA0, 0.02)
    b = sr.simulate(expr, ctrl, 200, yd, X0, ETA0, 0.02)
    for key in ("y", "u", "s", "x", "eta"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=1e-12, atol=1e-15, err_msg=key)
    kw = dict(
        steps=100,
        runs=20,
        x0=X0,
        eta0=ETA0,
        disturbance=sr.disturbance.Gaussian(0.0, 0.01),
        uncertainty={"b": 0.3},
        seed=2,
        threads=2,
    )
    ma, mb = sr.monte_carlo(py, ctrl, **kw), sr.monte_carlo(expr, ctrl, **kw)
    np.testing.assert_array_equal(ma.params["b"], mb.params["b"])
    assert ma.params["b"].std() > 0
    np.testing.assert_allclose(ma.metrics["rms_error"], mb.metrics["rms_error"], rtol=1e-10)
    sw = sr.sweep(py, ctrl, grid={"gamma": [0.2, -0.2]}, runs=4, steps=50, x0=X0, eta0=ETA0)
    assert len(sw.to_pandas()) == 8


def test_an_exception_in_a_callable_reaches_the_caller_with_its_traceback():
    def f(x, eta, p):
        if x[0] > 0.5:
            raise RuntimeError(f"model undefined at x1 = {x[0]:.3f}")
        return x[1]

    plant = sr.models.PythonPlant(2, 0, f=f, g=lambda x, eta, p: 1.0)
    ctrl = sr.SMPC(lam=[-0.5])
    for run in (
        lambda: sr.simulate(plant, ctrl, 100, reference=1.0, x0=[0.0, 0.0]),
        lambda: sr.monte_carlo(plant, ctrl, 100, 3, reference=1.0, x0=[0.0, 0.0]),
    ):
        with pytest.raises(RuntimeError, match="model undefined at x1 = ") as info:
            run()
        assert any(entry.name == "f" for entry in info.traceback), "the callable's frame is in the traceback"
    # after the error the plant is usable again
    res = sr.simulate(plant, ctrl, 10, reference=0.1, x0=[0.0, 0.0])
    assert not res.diverged


def test_nan_from_a_callable_flags_the_run():
    plant = sr.models.PythonPlant(2, 0, f=lambda x, eta, p: math.nan if x[0] > 0.05 else x[1], g=lambda x, eta, p: 1.0)
    res = sr.simulate(plant, sr.SMPC(lam=[-0.5]), 50, reference=0.1, x0=[0.0, 0.0])
    assert res.diverged and res.diverged_reason in ("non-finite input", "non-finite state")
    assert np.all(np.isnan(res.u[res.diverged_at :]))


def test_python_plant_argument_errors():
    ok = dict(r=2, eta_dim=0, f=lambda x, e, p: 0.0, g=lambda x, e, p: 1.0)
    with pytest.raises(TypeError, match="PythonPlant.f must be callable, got int"):
        sr.models.PythonPlant(**{**ok, "f": 3})
    with pytest.raises(TypeError, match="PythonPlant.p must be callable when eta_dim = 1 > 0"):
        sr.models.PythonPlant(**{**ok, "eta_dim": 1})
    with pytest.raises(ValueError, match="r must be an integer >= 1, got 0"):
        sr.models.PythonPlant(**{**ok, "r": 0})
    text = sr.models.PythonPlant(2, 0, f=lambda x, e, p: "fast", g=ok["g"])
    with pytest.raises(
        sr.ArgumentTypeError, match=r"^the result of PythonPlant.f must be a real number \(float\), got str$"
    ) as e:
        sr.simulate(text, sr.SMPC(lam=[-0.5]), 5)
    assert (e.value.name, e.value.value) == ("the result of PythonPlant.f", "fast")
    bad_p = sr.models.PythonPlant(2, 1, f=ok["f"], g=ok["g"], p=lambda x, e, p: [0.0, 1.0])
    with pytest.raises(
        sr.ParameterError, match=r"^the result of PythonPlant.p has length 2, but the plant has eta_dim = 1$"
    ) as e:
        sr.simulate(bad_p, sr.SMPC(lam=[-0.5]), 5)
    assert (e.value.name, e.value.allowed, e.value.value) == (
        "the result of PythonPlant.p",
        "the plant has eta_dim = 1",
        2,
    )
