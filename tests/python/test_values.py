"""Inputs that were accepted and silently gave NaN or inf (issue 16, defect 11): each is now a
``ValueError`` naming the argument and what is allowed, or a defined, finite result checked
against an independent computation."""

import math

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import disturbance as dist
from smpc_rs import uncertainty as unc

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
RUN = dict(reference=0.1, x0=[-0.05, 0.0])


def raises(call, cls, name, match):
    with pytest.raises(cls, match=match) as info:
        call()
    assert info.value.name == name
    return info.value


# A plant whose disturbance gain is 1/a: the ship's course loop with d scaled by 1/a.
SHIP_EQ = dict(f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3", g="ts^2*K/T")
PARAMS = {"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0}


def scaled(a):
    return sr.models.Expression(2, 0, **SHIP_EQ, dgain="-ts^2*K/T/a", params={**PARAMS, "a": a})


def test_a_disturbance_gain_that_is_not_finite_is_refused_or_stops_the_run():
    # Every run "diverged" before, even without a disturbance (inf * 0 = NaN).
    raises(
        lambda: scaled(0.0),
        sr.ParameterError,
        "Expression.dgain",
        r'Expression.dgain must be finite at the plant\'s parameters \(dgain = "-ts\^2\*K/T/a" at ts = 0.1, T = 114.64, '
        r"K = 0.063, alpha = 30, a = 0\), got -inf",
    )
    raises(lambda: scaled(1.0).with_params(a=0.0), sr.ParameterError, "Expression.dgain", "must be finite")
    raises(
        lambda: sr.models.Expression(1, 0, f="x1", g="1", dgain="1/0"), sr.ParameterError, "Expression.dgain", "got inf"
    )
    # Drawn per run: a run with a = 0 stops at k = 0 with its reason; the others are the
    # runs of their own a (a = 1: the ship, whose d enters with the ship's gain).
    mc = sr.monte_carlo(scaled(1.0), CTRL, 300, 16, disturbance=0.05, uncertainty={"a": unc.Choice([0.0, 1.0])}, **RUN)
    zero = mc.params["a"] == 0.0
    assert 0 < zero.sum() < 16
    assert np.all(mc.metrics["diverged_at"][zero] == 0)
    assert set(mc.metrics["diverged_reason"][zero]) == {"invalid plant parameters drawn"}
    ship = sr.simulate(SHIP, CTRL, 300, disturbance=0.05, **RUN).metrics()
    np.testing.assert_array_equal(mc.metrics["rms_error"][~zero], ship["rms_error"])
    # A PythonPlant: a constant gain must be finite; a callable's at the nominal parameters
    # is checked by every call, and at drawn ones stops the run.
    f = lambda x, eta, p: x[1]  # noqa: E731
    g = lambda x, eta, p: 1.0  # noqa: E731
    raises(lambda: sr.models.PythonPlant(2, 0, f, g, dgain=math.inf), sr.ParameterError, "PythonPlant.dgain", "finite")
    gain = lambda p: 1 / p["a"] if p["a"] else math.inf  # noqa: E731
    pp = sr.models.PythonPlant(2, 0, f, g, dgain=gain, params={"a": 0.0})
    raises(lambda: sr.simulate(pp, CTRL, 10), sr.ParameterError, "PythonPlant.dgain", "finite at the plant's nominal")
    mc = sr.monte_carlo(pp.with_params(a=1.0), CTRL, 10, 8, uncertainty={"a": unc.Choice([0.0, 2.0])})
    zero = mc.params["a"] == 0.0
    assert 0 < zero.sum() < 8 and np.all(mc.metrics["diverged_at"][zero] == 0)
    assert not mc.metrics["diverged"][~zero].any()


def test_a_sine_whose_phase_overflows_is_refused():
    raises(
        lambda: sr.monte_carlo(SHIP, CTRL, 20, 1, disturbance=dist.Sine(1.0, period=5e-324), **RUN),
        sr.ParameterError,
        "Sine.period",
        r"Sine.period must be long enough that 2 pi k / period \+ phase is finite for every step \(k up to 19: "
        r"a period of at least about 6.6e-307 steps\), got 5e-324",
    )
    # The shortest period the check lets through gives finite samples, the sine's own.
    for period, steps in [(1e-300, 20), (7.0, 20), (2.5, 200)]:
        sine = dist.Sine(0.01, period=period, phase=0.3)
        d = sr.monte_carlo(SHIP, CTRL, steps, 1, disturbance=sine, record=[0], **RUN).trajectories[0].d
        want = [0.01 * math.sin(2 * math.pi * k / period + 0.3) for k in range(steps)]
        assert np.all(np.isfinite(d))
        np.testing.assert_allclose(d, want, rtol=0, atol=1e-17)


def test_a_uniform_whose_width_overflows_is_refused():
    raises(
        lambda: sr.monte_carlo(SHIP, CTRL, 10, 1, disturbance=dist.Uniform(-1e308, 1e308), **RUN),
        sr.ParameterError,
        "Uniform.high",
        r"Uniform.high must be within f64::MAX of low = -1e308 \(high - low overflows\), got 1e308",
    )
    res = sr.monte_carlo(SHIP, CTRL, 50, 2, disturbance=dist.Uniform(-8e307, 8e307), record=[0], **RUN)
    d = res.trajectories[0].d
    assert np.all(np.isfinite(d)) and np.all(np.abs(d) <= 8e307) and np.ptp(d) > 1e307


def test_a_literal_too_large_for_a_double_is_refused():
    with pytest.raises(sr.ExpressionError, match="the number 1e99999 is too large for a double") as info:
        sr.models.Expression(2, 0, f="1e99999*x1", g="1")
    assert (info.value.name, info.value.position) == ("f", 0)
    # 1e308 is a double; a literal too small for one is 0, as numpy reads it.
    plant = sr.models.Expression(1, 0, f="1e308*x1 + 1e-99999", g="1")
    assert plant.drift_gain([1e-308], []) == (1e308 * 1e-308, 1.0)


def test_hf_share_of_a_run_with_no_input_is_zero():
    # At rest on its reference, with no disturbance, the law's input is 0 throughout.
    res = sr.simulate(SHIP, CTRL, 200, reference=0.0, x0=[0.0, 0.0])
    assert not np.any(res.u)
    m = res.metrics()
    assert m["hf_share"] == 0.0 and m["effort"] == 0.0 and m["rms_error"] == 0.0
    mc = sr.monte_carlo(SHIP, CTRL, 200, 3, reference=0.0, x0=[0.0, 0.0])
    assert np.all(mc.metrics["hf_share"] == 0.0) and mc.summary()["mean_hf_share"] == 0.0
    sw = sr.sweep(SHIP, CTRL, {"gamma": [0.0, 0.5]}, runs=3, steps=200, reference=0.0, x0=[0.0, 0.0])
    assert list(sw.aggregate()["mean_hf_share"]) == [0.0, 0.0]
    # A run with an input: the share of its energy as before, the numpy computation's.
    res = sr.monte_carlo(SHIP, CTRL, 200, 1, disturbance=dist.Sine(0.05, 3.0, phase=0.0), record=[0], **RUN)
    u = res.trajectories[0].u[100:]
    assert res.metrics["hf_share"][0] == pytest.approx(np.sum(highpass(u) ** 2) / np.sum(u**2), rel=1e-12)


def highpass(u, fc=0.25):
    """The second-order Butterworth high-pass of the metric (bilinear transform, at rest)."""
    k = math.tan(math.pi * fc)
    q = 1 / math.sqrt(2)
    norm = 1 / (1 + k / q + k * k)
    a1, a2 = 2 * (k * k - 1) * norm, (1 - k / q + k * k) * norm
    out = np.zeros_like(u)
    for n in range(len(u)):
        x1, x2 = (u[n - 1] if n >= 1 else 0.0), (u[n - 2] if n >= 2 else 0.0)
        y1, y2 = (out[n - 1] if n >= 1 else 0.0), (out[n - 2] if n >= 2 else 0.0)
        out[n] = norm * (u[n] - 2 * x1 + x2) - a1 * y1 - a2 * y2
    return out


def test_rms_error_of_errors_beyond_the_squares_range_is_finite():
    # y(k+1) = u(k), |u| <= 1, against a reference of 1e200: the errors are -1e200 (to 1 part
    # in 1e200), their squares beyond the doubles; the RMS is finite.
    plant = sr.models.Expression(1, 0, f="0", g="1")
    ctrl = sr.SMPC(lam=[], gamma=0.0, sigma=0.0, u_min=-1.0, u_max=1.0)
    for yd in (1e200, -3e307, 2e154):
        reference = np.full(101, yd)
        reference[::7] *= 0.5
        res = sr.simulate(plant, ctrl, 100, reference=reference, x0=[0.0])
        e = res.y - res.y_ref
        window = e[50:]
        m = np.max(np.abs(window))
        want = m * math.sqrt(np.mean((window / m) ** 2))  # scaled by the largest: no overflow
        got = res.metrics()["rms_error"]
        assert math.isfinite(got) and got == pytest.approx(want, rel=1e-14)
        mc = sr.monte_carlo(plant, ctrl, 100, 2, reference=reference, x0=[0.0])
        assert list(mc.metrics["rms_error"]) == [got, got]


@pytest.mark.parametrize(
    "level, allowed",
    [
        (
            10,
            r"a relative half-width below 1 \(K \(1 \+ rel U\(-1, 1\)\) with rel >= 1 can be zero or change sign; 10 % is 0.1\)",
        ),
        (1.0, "a relative half-width below 1"),
        (unc.Uniform(2.0), "a relative half-width below 1"),
        (unc.Normal(1.0), r"a relative standard deviation below 1 \(K \(1 \+ rel_std N\(0, 1\)\) with rel_std >= 1"),
    ],
)
def test_relative_levels_that_flip_a_parameters_sign_are_refused(level, allowed):
    value = level if isinstance(level, (int, float)) else next(iter(vars(level).values()))
    err = raises(
        lambda: sr.monte_carlo(SHIP, CTRL, 10, 4, uncertainty={"K": level}),
        sr.ParameterError,
        'uncertainty["K"]',
        rf'uncertainty\["K"\] must be {allowed}.*, got {value:g}$',
    )
    assert err.value == value
    with pytest.raises(sr.ParameterError, match=r'uncertainty\["K"\] must be a relative'):
        sr.sweep(SHIP, CTRL, {"uncertainty.K": [0.1, level]}, runs=2, steps=10)


def test_levels_below_one_keep_the_parameters_sign():
    # {"K": 10} drew a negative K in 44 % of runs; below 1 no uniform draw changes sign:
    # K (1 + rel u), u in [-1, 1).
    mc = sr.monte_carlo(SHIP, CTRL, 2, 20_000, uncertainty={"K": 0.99, "T": 0.999})
    for name, rel in (("K", 0.99), ("T", 0.999)):
        nominal = SHIP.params[name]
        drawn = mc.params[name] / nominal
        assert drawn.min() > 0 and drawn.min() < 1 - 0.98 * rel and drawn.max() > 1 + 0.98 * rel
        assert drawn.max() < 1 + rel
