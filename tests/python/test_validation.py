"""Every bad input gets a ValueError/TypeError naming the argument and the allowed range."""

import math

import numpy as np
import pytest

import smpc_rs as sr

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"lam": [-1.5]},
            r"lam = \[-1\.5\] gives H\(z\) = z - 1\.5, which is not Schur: its root z = 1\.500000 has \|z\| = 1\.500000",
        ),
        ({"lam": [1.0]}, r"not Schur: its root z = -1\.000000 has \|z\| = 1\.000000"),
        ({"lam": [1.0, -2.0]}, r"H\(z\) = z\^2 - 2\*z \+ 1, which is not Schur"),
        ({"lam": [math.nan]}, r"lam must be finite, but entry 0 is NaN"),
        ({"lam": [-0.5], "gamma": 1.0}, r"gamma must be in the open interval \(-1, 1\), got 1"),
        ({"lam": [-0.5], "gamma": -1.0}, r"gamma must be in the open interval \(-1, 1\), got -1"),
        ({"lam": [-0.5], "gamma": math.nan}, r"gamma must be in the open interval \(-1, 1\), got NaN"),
        ({"lam": [-0.5], "sigma": 1.0}, r"sigma must be in the interval \[0, 1\), got 1"),
        ({"lam": [-0.5], "sigma": -0.1}, r"sigma must be in the interval \[0, 1\), got -0\.1"),
        ({"lam": [-0.5], "weight": -1e-3}, r"weight must be a finite number >= 0, got -0\.001"),
        ({"lam": [-0.5], "weight": math.inf}, r"weight must be a finite number >= 0, got inf"),
        ({"lam": [-0.5], "u_min": 1.0, "u_max": 0.5}, r"u_min must be <= u_max = 0\.5, got 1"),
        ({"lam": [-0.5], "u_max": math.nan}, r"u_max must be a finite number, got NaN"),
    ],
)
def test_controller_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sr.SMPC(**kwargs)


def test_controller_types():
    with pytest.raises(TypeError, match="gamma"):
        sr.SMPC(lam=[-0.5], gamma="fast")
    with pytest.raises(TypeError, match="lam"):
        sr.SMPC(lam=None)


def test_controller_accepts_the_extended_ranges():
    c = sr.SMPC(lam=[-0.5], gamma=-0.9, sigma=0.0, weight=0.0, u_min=-1.0, u_max=-1.0)
    assert (c.gamma, c.sigma, c.u_min, c.u_max, c.r) == (-0.9, 0.0, -1.0, -1.0, 2)
    assert c.surface_roots() == [(0.5, 0.0)]
    assert repr(sr.SMPC(lam=[-0.5])) == (
        "SMPC(lam=[-0.5], gamma=0.5, sigma=0.5, weight=0.0, u_min=None, u_max=None, du_max=None, du_min=None, "
        "u_prev0=0.0, horizon=1, rate_weight=0.0, integral_gain=0.0)"
    )


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (
            {"steps": 0},
            ValueError,
            r"steps must be an integer in \[1, 2\*\*31\] \(the random draws count steps in 32 bits\), got 0",
        ),
        (
            {"steps": -5},
            ValueError,
            r"steps must be an integer in \[1, 2\*\*31\] \(the random draws count steps in 32 bits\), got -5",
        ),
        (
            {"steps": 10**15},
            ValueError,
            r"steps must be an integer in \[1, 2\*\*31\] \(the random draws count steps in 32 bits\), got 1000000000000000",
        ),
        ({"steps": 2.5}, TypeError, r"steps must be an integer, got float"),
        ({"x0": [0.1]}, ValueError, r"x0 has length 1, but the plant has r states xi = \[y\(0\) .. y\(r-1\)\] \(2\)"),
        ({"x0": [0.1, math.inf]}, ValueError, r"x0 must be finite, but entry 1 is inf"),
        ({"x0": [[0.1, 0.2]]}, ValueError, r"x0 must be a 1-D sequence of floats, got an array of shape \(1, 2\)"),
        ({"x0": "ab"}, TypeError, r"x0 must be a 1-D sequence of floats, got str"),
        ({"eta0": [0.0]}, ValueError, r"eta0 has length 1, but the plant has eta_dim internal states \(0\)"),
        (
            {"reference": np.zeros(11)},
            ValueError,
            r"reference has length 11, but at least 12 samples are needed \(y_d\(0\) \.\. y_d\(steps \+ r - 1\)\)",
        ),
        ({"reference": np.full(12, math.nan)}, ValueError, r"reference must be finite, but entry 0 is NaN"),
        ({"reference": math.inf}, ValueError, r"reference must be a finite number, got inf"),
        (
            {"reference": np.zeros((12, 1))},
            ValueError,
            r"reference must be a float or a 1-D array of floats, got an array of shape \(12, 1\)",
        ),
        ({"reference": {"a": 1}}, TypeError, r"reference must be a float or a 1-D array of floats, got dict"),
        (
            {"disturbance": np.zeros(9)},
            ValueError,
            r"disturbance has length 9, but at least 10 samples are needed \(d\(0\) \.\. d\(steps - 1\)\)",
        ),
        ({"disturbance": math.nan}, ValueError, r"disturbance must be a finite number, got NaN"),
        (
            {"controller": sr.SMPC(lam=[])},
            ValueError,
            r"lam has length 0, but the plant has relative degree r = 2, so lam needs r - 1 = 1 entries",
        ),
        (
            {"controller": "smpc"},
            TypeError,
            r"controller must be an smpc_rs.SMPC, ReachingLawSMC or BoundaryLayerSMC, got str",
        ),
        ({"plant": "ship"}, TypeError, r"plant must be an smpc_rs.models plant, got str"),
        (
            {"model": sr.models.InternalBenchmark()},
            ValueError,
            r"model must have the plant's shape \(r = 2, eta_dim = 0\), got r = 2, eta_dim = 2",
        ),
        ({"model": 3}, TypeError, r"model must be an smpc_rs.models plant or None, got int"),
    ],
)
def test_simulate_validation(kwargs, error, message):
    args = {"plant": SHIP, "controller": CTRL, "steps": 10, "reference": 0.0, "x0": [-0.05, 0.0], "disturbance": 0.05}
    args.update(kwargs)
    with pytest.raises(error, match=message):
        sr.simulate(**args)


def test_an_extra_long_reference_is_fine_and_only_its_head_is_used():
    yd = np.linspace(0, 1, 100)
    res = sr.simulate(SHIP, CTRL, steps=10, reference=yd)
    np.testing.assert_array_equal(res.y_ref, yd[:10])
    # NaN beyond the samples the run needs is not read, hence not an error.
    yd[12:] = np.nan
    sr.simulate(SHIP, CTRL, steps=10, reference=yd)


def test_absurd_sizes_are_a_memory_error_not_a_crash():
    # Each beyond any address space (128 TiB); smaller ones under a memory limit in
    # test_memory_limits.py.
    with pytest.raises(MemoryError, match=r"runs = 1000000000000000 \(302 bytes each\) needs about .* GiB"):
        sr.monte_carlo(SHIP, CTRL, steps=10, runs=10**15)
    with pytest.raises(MemoryError, match=r"and steps x len\(record\) = 2147483648000000 \(80 bytes each\) need"):
        sr.monte_carlo(SHIP, CTRL, steps=2**31, runs=10**6, record=range(10**6))
    with pytest.raises(MemoryError, match=r"grid points x runs = 1000000000000000 \(169 bytes each\)"):
        sr.sweep(SHIP, CTRL, {"gamma": [0.1] * 10**6}, 10**9, 10)
