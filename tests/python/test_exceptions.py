"""smpc_rs.exceptions: each class raised by a real bad input, with its attributes, and
still caught by the ValueError/TypeError handlers written before the classes existed."""

import math
import pickle

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.distributed import concat

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5])


def raised(call, cls):
    """The exception ``call()`` raises, asserted to be a ``cls``."""
    with pytest.raises(cls) as info:
        call()
    return info.value


def test_the_hierarchy_keeps_existing_handlers_working():
    for cls in (sr.ParameterError, sr.ExpressionError, sr.MismatchError):
        assert issubclass(cls, sr.SmpcError) and issubclass(cls, ValueError)
    assert issubclass(sr.ArgumentTypeError, TypeError) and not issubclass(sr.ArgumentTypeError, ValueError)
    # No input reaches an InternalError (a worker that panics, a result buffer of the
    # wrong size: the latter is unit-tested in src/python/convert.rs); an
    # `except ValueError` around a study must not swallow one.
    assert issubclass(sr.InternalError, RuntimeError)
    assert not issubclass(sr.InternalError, (ValueError, TypeError, sr.SmpcError))
    assert sr.exceptions.__all__ == [
        "SmpcError",
        "ParameterError",
        "ExpressionError",
        "MismatchError",
        "UnknownKeyError",
        "ConcurrentUseError",
        "ArgumentTypeError",
        "InternalError",
        "SmpcWarning",
    ]
    # A missing key of a result's table: a KeyError for dict-minded code, and an SmpcError.
    assert issubclass(sr.UnknownKeyError, KeyError) and issubclass(sr.UnknownKeyError, sr.SmpcError)
    # A law stepped from two threads at once: an SmpcError, and a RuntimeError as Python's
    # own for a resource used without the lock it needs.
    assert issubclass(sr.ConcurrentUseError, sr.SmpcError) and issubclass(sr.ConcurrentUseError, RuntimeError)
    # Warnings are warnings, never errors an `except ValueError` would catch.
    assert issubclass(sr.SmpcWarning, UserWarning) and not issubclass(sr.SmpcWarning, ValueError)
    assert issubclass(sr.analysis.ZeroDynamicsWarning, sr.SmpcWarning)


@pytest.mark.parametrize(
    "call, name, allowed, value",
    [
        # core errors (src/error.rs), mapped in src/python/error.rs
        (lambda: sr.SMPC(lam=[-0.5], gamma=1.0), "gamma", "in the open interval (-1, 1)", 1.0),
        (lambda: sr.SMPC(lam=[-0.5], sigma=-0.1), "sigma", "in the interval [0, 1)", -0.1),
        (
            lambda: sr.SMPC(lam=[-1.5]),
            "lam",
            "such that H(z) is Schur (every root strictly inside the unit circle)",
            [-1.5],
        ),
        (lambda: sr.SMPC(lam=[math.nan]), "lam", "finite numbers", math.nan),
        (
            lambda: sr.simulate(SHIP, CTRL, 10, x0=[0.1]),
            "x0",
            "the plant has r states xi = [y(0) .. y(r-1)] (2)",
            1,
        ),
        (lambda: sr.simulate(SHIP, CTRL, 10, x0=[0.1, math.inf]), "x0", "finite numbers", math.inf),
        (lambda: sr.simulate(SHIP, CTRL, 0), "steps", sr._core.STEPS_ALLOWED, 0),
        (lambda: sr.monte_carlo(SHIP, CTRL, 2**62, 2), "steps", sr._core.STEPS_ALLOWED, 2**62),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"K": sr.uncertainty.Normal(-0.1)}),
            'uncertainty["K"]',
            "a relative standard deviation >= 0",
            -0.1,
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"Q": 0.1}),
            "uncertainty",
            "keyed by parameters of ShipCourse (ts, T, K, alpha)",
            "Q",
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, transient=10),
            "transient",
            "an integer in [0, steps) = [0, 10)",
            10,
        ),
        (
            lambda: sr._core.Plant("Boat"),
            "kind",
            "ShipCourse, Manipulator, InternalBenchmark, NonMinimumPhase",
            "Boat",
        ),
        (lambda: sr._core.Plant("ShipCourse", {"Q": 1.0}), "Q", "a parameter of ShipCourse (ts, T, K, alpha)", None),
        # raised by the Python layer (smpc_rs._args)
        (lambda: sr.monte_carlo(SHIP, CTRL, 10, 0), "runs", "an integer >= 1", 0),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, threads=0),
            "threads",
            "an integer in [1, 1024] or None (all cores)",
            0,
        ),
        (lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, seed=-3), "seed", "an integer in [0, 2**64)", -3),
        # raised by the core's argument checks: the value as given, an int beyond 64 bits too
        (lambda: sr.simulate(SHIP, CTRL, 10, seed=-3), "seed", "an integer in [0, 2**64)", -3),
        (lambda: sr.simulate(SHIP, CTRL, 10, seed=2**64), "seed", "an integer in [0, 2**64)", 2**64),
        (lambda: sr.simulate(SHIP, CTRL, 10**30), "steps", sr._core.STEPS_ALLOWED, 10**30),
        (lambda: sr.simulate(SHIP, CTRL, 0), "steps", sr._core.STEPS_ALLOWED, 0),
        (lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, record=[0, -1]), "record[1]", "an integer in [0, 2**64)", -1),
        (
            lambda: sr.disturbance.Constant(0.1, channel=("x", 0)),
            "channel",
            "'matched', ('x', i) or ('eta', i) with i >= 1",
            ("x", 0),
        ),
        (lambda: sr.simulate(SHIP, CTRL, 10, x0=[[0.1, 0.0]]), "x0", "a 1-D sequence of floats", (1, 2)),
    ],
)
def test_parameter_errors_carry_the_argument_the_range_and_the_value(call, name, allowed, value):
    err = raised(call, sr.ParameterError)
    assert (err.name, err.allowed) == (name, allowed) and name in str(err)
    assert err.value == value or (math.isnan(value) and math.isnan(err.value))
    assert isinstance(err, ValueError) and isinstance(err, sr.SmpcError)


FLOAT_RANGE = "a real number within the float range (magnitude below 1.8e308)"


def python_plant(**kwargs):
    return sr.models.PythonPlant(2, 0, f=lambda x, eta, p: 0.0, g=lambda x, eta, p: 1.0, **kwargs)


@pytest.mark.parametrize(
    "call, name, allowed, given",
    [
        # the core's checks (src/python/args.rs): a real, an integer, an item of a vector
        (lambda v: sr.SMPC(lam=[-0.5], gamma=v), "gamma", FLOAT_RANGE, 10**400),
        (lambda v: sr.SMPC(lam=[-0.5], u_max=v), "u_max", FLOAT_RANGE, -(10**400)),
        (lambda v: sr.SMPC(lam=[-0.5], horizon=v), "horizon", "an integer in [-2**63, 2**63)", 2**70),
        (lambda v: sr.SMPC(lam=[-0.5], horizon=v), "horizon", "an integer in [-2**63, 2**63)", np.uint64(2**63)),
        (lambda v: sr.simulate(SHIP, CTRL, 10, divergence_threshold=v), "divergence_threshold", FLOAT_RANGE, 10**400),
        (lambda v: sr.SMPC(lam=[v]), "lam[0]", FLOAT_RANGE, 10**400),
        (lambda v: CTRL.bind(SHIP).step([0.0, v]), "xi[1]", FLOAT_RANGE, 10**400),
        (lambda v: CTRL.bind(SHIP).step(np.array([0.0, v], dtype=object)), "xi[1]", FLOAT_RANGE, 10**400),
        (lambda v: sr.models.ShipCourse(K=v), "ShipCourse.K", FLOAT_RANGE, 10**400),
        (lambda v: SHIP.with_params(T=v), "ShipCourse.T", FLOAT_RANGE, -(10**400)),
        (lambda v: sr.models.Expression(2, 0, f="a*x1", g="1", params={"a": v}), "Expression.a", FLOAT_RANGE, 10**400),
        (lambda v: python_plant(params={"a": v}), "PythonPlant.a", FLOAT_RANGE, 10**400),
        (lambda v: SHIP.drift_gain([0.0, 0.0], [v]), "eta[0]", FLOAT_RANGE, 10**400),
        (lambda v: sr.estimation.EKF(SHIP, 1e-4, 1e-2, d0=v), "d0", FLOAT_RANGE, 10**400),
        (lambda v: sr.estimation.EKF(SHIP, 1e-4, 1e-2).step(v), "y", FLOAT_RANGE, 10**400),
        (lambda v: sr.estimation.EKF(SHIP, 1e-4, 1e-2).step(0.1, u=v), "u", FLOAT_RANGE, 10**400),
        (lambda v: sr.estimation.EKF(SHIP, 1e-4, 1e-2).transition([0.0, 0.0], 0.0, d=v), "d", FLOAT_RANGE, 10**400),
        # the Python layer's (smpc_rs._args): the same rules, the same attributes
        (lambda v: sr.simulate(SHIP, CTRL, 10, x0=[0.0, v]), "x0[1]", FLOAT_RANGE, 10**400),
        (lambda v: sr.simulate(SHIP, CTRL, 10, x0=np.array([0.0, v], dtype=object)), "x0[1]", FLOAT_RANGE, 10**400),
        (lambda v: sr.monte_carlo(SHIP, CTRL, 10, 2, x0_spread=v), "x0_spread", FLOAT_RANGE, 10**400),
    ],
)
def test_a_value_out_of_range_is_reported_as_given_not_as_its_text(call, name, allowed, given):
    err = raised(lambda: call(given), sr.ParameterError)
    assert (err.name, err.allowed) == (name, allowed)
    assert err.value is given  # the object itself: its type and all its digits
    assert str(err).startswith(f"{name} must be {allowed}, got ")


REALS = "a 1-D sequence of floats"

#: Entry points taking a 1-D array of real numbers, checked by the core (``args::reals``,
#: the step API's reader) or by the Python layer (``_args.vector``): ``(call, name)``.
VECTOR_ARGUMENTS = {
    "SMPC(lam) [core]": (lambda v: sr.SMPC(lam=v), "lam"),
    "law.step(xi) [core]": (lambda v: CTRL.bind(SHIP).step(v), "xi"),
    "Plant.drift_gain(xi) [core]": (lambda v: SHIP.drift_gain(v), "xi"),
    "Plant.internal(eta) [core]": (lambda v: sr.models.InternalBenchmark().internal([0.0, 0.0], v), "eta"),
    "EKF(x0) [core]": (lambda v: sr.estimation.EKF(SHIP, 1e-4, 1e-2, x0=v), "x0"),
    "simulate(x0) [Python]": (lambda v: sr.simulate(SHIP, CTRL, 5, x0=v), "x0"),
    "simulate(eta0) [Python]": (lambda v: sr.simulate(sr.models.InternalBenchmark(), CTRL, 5, eta0=v), "eta0"),
}

#: What is not a 1-D array of real numbers, read as numpy reads it: ``(make the value,
#: the class, what the message says was given, the value reported)``; ``None`` for the
#: value as given. Real numbers of another shape (a nested list, a number) are a
#: ParameterError holding the shape; anything else a type error.
NOT_VECTORS = [
    (lambda: [[0.1, 0.2]], sr.ParameterError, "an array of shape (1, 2)", (1, 2)),
    (lambda: [[0.1], [0.2]], sr.ParameterError, "an array of shape (2, 1)", (2, 1)),
    (lambda: ((0.1, 0.2),), sr.ParameterError, "an array of shape (1, 2)", (1, 2)),
    (lambda: [[[0.1, 0.2]]], sr.ParameterError, "an array of shape (1, 1, 2)", (1, 1, 2)),
    (lambda: [[]], sr.ParameterError, "an array of shape (1, 0)", (1, 0)),
    (lambda: [[True, 0.5]], sr.ParameterError, "an array of shape (1, 2)", (1, 2)),
    (lambda: np.zeros((2, 1)), sr.ParameterError, "an array of shape (2, 1)", (2, 1)),
    (lambda: np.zeros((1, 2), dtype=object), sr.ParameterError, "an array of shape (1, 2)", (1, 2)),
    (lambda: np.array(0.5), sr.ParameterError, "an array of shape ()", ()),
    (lambda: 0.5, sr.ParameterError, "the number 0.5", ()),
    (lambda: [[0.1], [0.1, 0.2]], sr.ArgumentTypeError, "a list holding list", None),
    (lambda: [0.1, [0.2]], sr.ArgumentTypeError, "a list holding list", None),
    (lambda: "0.1", sr.ArgumentTypeError, "str", None),
    (lambda: b"0.1", sr.ArgumentTypeError, "bytes", None),
    (lambda: ["0.1", "0.2"], sr.ArgumentTypeError, "a list holding str", None),
    (lambda: [True, False], sr.ArgumentTypeError, "a list holding bool", None),
    (lambda: [0.5, True], sr.ArgumentTypeError, "a list holding bool", None),
    (lambda: [[True, False]], sr.ArgumentTypeError, "a list holding bool", None),
    (lambda: np.array([True, False]), sr.ArgumentTypeError, "an array of dtype bool", None),
    (lambda: np.zeros((2, 2), dtype=bool), sr.ArgumentTypeError, "an array of dtype bool", None),
    (lambda: np.array([0.1, "x"], dtype=object), sr.ArgumentTypeError, "an array of dtype object holding str", None),
    (lambda: {"a": 0.1}, sr.ArgumentTypeError, "dict", None),
    (lambda: {0.1, 0.2}, sr.ArgumentTypeError, "set", None),
    (lambda: (v for v in [0.1, 0.2]), sr.ArgumentTypeError, "generator", None),
    (lambda: object(), sr.ArgumentTypeError, "object", None),
]


@pytest.mark.parametrize("entry", VECTOR_ARGUMENTS)
@pytest.mark.parametrize("make, cls, got, reported", NOT_VECTORS)
def test_every_vector_argument_refuses_what_is_no_vector_alike_in_both_layers(entry, make, cls, got, reported):
    call, name = VECTOR_ARGUMENTS[entry]
    given = make()
    err = raised(lambda: call(given), cls)
    assert str(err) == f"{name} must be {REALS}, got {got}"
    assert (err.name, err.allowed) == (name, REALS)
    if reported is None:
        assert err.value is given
    else:
        assert err.value == reported and type(err.value) is tuple


def test_an_expression_error_points_into_the_expression():
    err = raised(lambda: sr.models.Expression(2, 0, f="a*x1", g="1 + (x2 * ", params={"a": 1.0}), sr.ExpressionError)
    assert (err.name, err.expression, err.position) == ("g", "1 + (x2 * ", 10)
    assert err.problem == "expected a number, a name or '(', found the end of the expression"
    assert str(err) == f'g = "1 + (x2 * ": at position 10: {err.problem}'
    err = raised(lambda: sr.models.Expression(2, 1, f="x1", g="1", p=["eta1 + x3"]), ValueError)
    assert isinstance(err, sr.ExpressionError)
    assert (err.name, err.position, err.problem) == (
        "p[0]",
        7,
        'unknown name "x3" (known: x1..x2, eta1, no parameters, pi, e)',
    )
    assert err.expression[err.position :].startswith("x3")
    # Longer than 80 characters: the expression is whole, the message shows the part around the position.
    src = "x1 + " * 40 + "y"
    err = raised(lambda: sr.models.Expression(2, 0, f=src, g="1"), sr.ExpressionError)
    assert err.position == len(src) - 1 and err.expression == src and f'f = "...{src[-31:]}"' in str(err)


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: sr.simulate(SHIP, sr.SMPC(lam=[-0.5, 0.1]), 10),
            r"lam has length 2, but the plant has relative degree r = 2, so lam needs r - 1 = 1 entries",
        ),
        (
            lambda: sr.simulate(SHIP, CTRL, 10, model=sr.models.InternalBenchmark()),
            r"model must have the plant's shape \(r = 2, eta_dim = 0\), got r = 2, eta_dim = 2",
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, disturbance=sr.disturbance.Constant(0.1, channel=("eta", 1))),
            r"disturbance channel eta1: the plant has eta_dim = 0",
        ),
        (
            lambda: concat([sr.monte_carlo(SHIP, CTRL, 10, 2), sr.monte_carlo(SHIP, CTRL, 10, 2, first_run=5)]),
            r"runs \[0, 2\) are followed by a chunk starting at 5",
        ),
    ],
)
def test_mismatch_errors_name_both_sides(call, message):
    with pytest.raises(ValueError, match=message) as info:
        call()
    assert isinstance(info.value, sr.MismatchError)


class Wind(sr.disturbance.Disturbance):
    """A disturbance class the core does not know."""


@pytest.mark.parametrize(
    "call, name, allowed, value",
    [
        (lambda: sr.simulate(SHIP, CTRL, 2.5), "steps", "an integer", 2.5),
        (
            lambda: sr.simulate(SHIP, "smpc", 10),
            "controller",
            "an smpc_rs.SMPC, ReachingLawSMC or BoundaryLayerSMC",
            "smpc",
        ),
        (lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, seed=1.0), "seed", "an integer", 1.0),
        (lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, hf_cutoff="high"), "hf_cutoff", "a real number", "high"),
        (lambda: sr.disturbance.Gaussian(0.0, "big"), "Gaussian.std", "a real number", "big"),
        (lambda: sr.uncertainty.Choice([1.0, None]), "Choice.values[1]", "a real number", None),
        (lambda: sr.models.Expression(2, 0, f=1, g="1"), "Expression.f", "a string", 1),
        (lambda: SHIP.with_params(Q=1.0), "Q", "a parameter of ShipCourse (ts, T, K, alpha)", 1.0),
        # the core reads each parameter value and vector as given (src/python/plant.rs, estimation.rs)
        (lambda: sr.models.ShipCourse(K=True), "ShipCourse.K", "a real number", True),
        (lambda: SHIP.with_params(K="0.1"), "ShipCourse.K", "a real number", "0.1"),
        (
            lambda: sr.models.Expression(2, 0, f="a*x1", g="1", params={"a": None}),
            "Expression.a",
            "a real number",
            None,
        ),
        (lambda: python_plant(params=[("a", 1j)]), "PythonPlant.a", "a real number", 1j),
        (lambda: sr.estimation.EKF(SHIP, 1e-4, 1e-2, d0=np.True_), "d0", "a real number", np.True_),
        (lambda: sr.estimation.EKF(SHIP, 1e-4, 1e-2).step("0.1"), "y", "a 1-D sequence of floats", "0.1"),
        (lambda: sr.estimation.EKF(SHIP, 1e-4, 1e-2).step(0.1, u=False), "u", "a real number", False),
        (lambda: sr.estimation.EKF(SHIP, 1e-4, 1e-2).measurement(["0"]), "state", "a 1-D sequence of floats", ["0"]),
    ],
)
def test_type_errors_carry_the_argument_and_what_is_accepted(call, name, allowed, value):
    err = raised(call, sr.ArgumentTypeError)
    assert (err.name, err.allowed, err.value) == (name, allowed, value)
    assert isinstance(err, TypeError) and not isinstance(err, ValueError)


def test_objects_the_core_cannot_read_are_type_errors_from_the_core():
    # A Disturbance subclass the core has no variant for, alone or in a sum.
    for disturbance in (Wind(), sr.disturbance.Constant(0.1) + Wind()):
        err = raised(lambda d=disturbance: sr.monte_carlo(SHIP, CTRL, 10, 2, disturbance=d), sr.ArgumentTypeError)
        assert err.name == "disturbance term" and isinstance(err.value, Wind)
        assert str(err).endswith("(Constant, Gaussian, Uniform, Sine, RandomWalk, Sequence), got Wind")
        assert "no attribute 'value'" in str(err.__cause__)

    class Skewed(sr.uncertainty.Uncertainty):
        def _values(self):
            return []

    err = raised(lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"K": Skewed()}), sr.ArgumentTypeError)
    assert err.name == "uncertainty" and isinstance(err.value, Skewed)
    # The core's typed signature: keywords only.
    with pytest.raises(TypeError, match="takes 0 positional arguments"):
        sr._core.monte_carlo(SHIP._core, CTRL)


def test_a_subclass_of_a_known_process_crosses_with_its_fields():
    class Gust(sr.disturbance.Constant):
        pass

    a = sr.monte_carlo(SHIP, CTRL, 50, 3, disturbance=Gust(0.05), record=[1])
    b = sr.monte_carlo(SHIP, CTRL, 50, 3, disturbance=0.05, record=[1])
    np.testing.assert_array_equal(a.trajectories[1].d, np.full(50, 0.05))
    np.testing.assert_array_equal(a.trajectories[1].y, b.trajectories[1].y)


@pytest.mark.parametrize(
    "call, cls",
    [
        (lambda: sr.SMPC(lam=[-0.5], gamma=1.0), sr.ParameterError),
        (lambda: sr.models.Expression(2, 0, f="x1 +", g="1"), sr.ExpressionError),
        (lambda: sr.simulate(SHIP, sr.SMPC(lam=[]), 10), sr.MismatchError),
        (lambda: sr.simulate(SHIP, CTRL, 2.5), sr.ArgumentTypeError),
    ],
)
def test_exceptions_pickle_with_their_attributes(call, cls):
    # Studies on Dask or process pools send a worker's exception back by pickle.
    err = raised(call, cls)
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is cls and str(back) == str(err) and back.args == err.args
    assert vars(back) == vars(err)
