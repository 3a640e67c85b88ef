"""Built-in plants: parameters, defaults, and f, g, p against the issue's equations."""

import inspect
import math

import numpy as np
import pytest
from oracle import oracle_for

import smpc_rs as sr
from smpc_rs import _core

MODELS = [sr.models.ShipCourse, sr.models.Manipulator, sr.models.InternalBenchmark, sr.models.NonMinimumPhase]


@pytest.mark.parametrize("cls", MODELS)
def test_python_defaults_match_the_rust_defaults(cls):
    sig = inspect.signature(cls.__init__)
    py_defaults = {n: p.default for n, p in sig.parameters.items() if n != "self"}
    assert py_defaults == {name: default for name, default, _ in _core.PLANT_PARAMS[cls.__name__]}
    assert cls().params == py_defaults
    assert list(cls().params) == list(py_defaults), "declaration order"


@pytest.mark.parametrize("cls", MODELS)
def test_equations_match_the_oracle_at_random_points(cls):
    rng = np.random.default_rng(1)
    plant = cls()
    twin = oracle_for(plant)
    assert (plant.r, plant.eta_dim) == (twin.r, twin.eta_dim)
    assert plant.disturbance_gain == pytest.approx(twin.dgain, rel=1e-15)
    for _ in range(50):
        xi = list(rng.uniform(-2, 2, plant.r))
        eta = list(rng.uniform(-2, 2, plant.eta_dim))
        f, g = plant.drift_gain(xi, eta)
        assert f == pytest.approx(twin.f(xi, eta), rel=1e-14, abs=1e-15)
        assert g == pytest.approx(twin.g(xi, eta), rel=1e-14)
        assert plant.internal(xi, eta) == pytest.approx(twin.p(xi, eta), rel=1e-14, abs=1e-15)


def test_ship_is_eq_26():
    ship = sr.models.ShipCourse(ts=0.2, T=100.0, K=0.05, alpha=20.0)
    x1, x2 = 0.1, 0.13
    f, g = ship.drift_gain([x1, x2])
    a = 0.2 / 100.0
    assert f == pytest.approx((a - 1) * x1 + (2 - a) * x2 - 20.0 / (100.0 * 0.2) * (x2 - x1) ** 3, rel=1e-15)
    assert g == pytest.approx(0.2**2 * 0.05 / 100.0, rel=1e-15)
    assert ship.disturbance_gain == pytest.approx(-g, rel=1e-15)


def test_params_and_with_params():
    ship = sr.models.ShipCourse(ts=0.1)
    assert (ship.r, ship.eta_dim) == (2, 0)
    assert ship.params == {"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0}
    other = ship.with_params(K=0.07)
    assert isinstance(other, sr.models.ShipCourse)
    assert other.params["K"] == 0.07 and ship.params["K"] == 0.063
    assert other != ship and other == sr.models.ShipCourse(K=0.07)
    assert hash(other) == hash(sr.models.ShipCourse(K=0.07))
    assert repr(ship) == "ShipCourse(ts=0.1, T=114.64, K=0.063, alpha=30.0)"
    ib = sr.models.InternalBenchmark()
    assert (ib.r, ib.eta_dim) == (2, 2)
    with pytest.raises(TypeError, match="ShipCourse has no parameter 'Q'; its parameters are ts, T, K, alpha"):
        ship.with_params(Q=1.0)
    with pytest.raises(TypeError, match="ShipCourse.K must be a real number, got str"):
        sr.models.ShipCourse(K="big")


@pytest.mark.parametrize(
    "cls, kwargs, message",
    [
        (sr.models.ShipCourse, {"T": -1.0}, r"ShipCourse\.T must be a finite number > 0, got -1"),
        (sr.models.ShipCourse, {"ts": 0.0}, r"ShipCourse\.ts must be a finite number > 0, got 0"),
        (sr.models.ShipCourse, {"K": 0.0}, r"ShipCourse\.K must be a finite nonzero number"),
        (sr.models.ShipCourse, {"alpha": math.nan}, r"ShipCourse\.alpha must be a finite number, got NaN"),
        (sr.models.Manipulator, {"m": math.inf}, r"Manipulator\.m must be a finite number > 0, got inf"),
        (sr.models.Manipulator, {"l": -2.0}, r"Manipulator\.l must be a finite number > 0"),
        (sr.models.InternalBenchmark, {"c4": -math.inf}, r"InternalBenchmark\.c4 must be a finite number"),
    ],
)
def test_bad_parameters_are_rejected_by_name(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


def test_drift_gain_checks_lengths():
    with pytest.raises(ValueError, match="xi has length 1, but the plant needs 2"):
        sr.models.ShipCourse().drift_gain([0.1])
    with pytest.raises(ValueError, match="eta has length 0, but the plant needs 2"):
        sr.models.InternalBenchmark().internal([0.1, 0.2], [])
