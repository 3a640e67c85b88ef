"""Built-in plants: parameters, defaults, and f, g, p against the issue's equations."""

import inspect
import math
import pickle

import numpy as np
import pytest
from oracle import oracle_for

import smpc_rs as sr
from smpc_rs import _core
from smpc_rs._docstrings import plain
from smpc_rs.exceptions import ArgumentTypeError

MODELS = [sr.models.ShipCourse, sr.models.Manipulator, sr.models.InternalBenchmark, sr.models.NonMinimumPhase]


def core_params(cls):
    """``[(name, default, doc)]`` of ``cls``'s model in the core's list."""
    return _core.PLANT_PARAMS[cls.__name__]


def scaled(cls):
    """Values other than the defaults (each within its model's range), one per parameter."""
    return [1.5 * default for _, default, _ in core_params(cls)]


def test_the_classes_are_the_cores_list():
    assert list(_core.PLANT_PARAMS) == list(_core.PLANT_KINDS) == [cls.__name__ for cls in MODELS]
    assert all(cls._kind == cls.__name__ for cls in MODELS)


@pytest.mark.parametrize("cls", MODELS)
def test_the_signature_is_the_cores_parameters_and_defaults(cls):
    keyword = inspect.Parameter.POSITIONAL_OR_KEYWORD
    want = [
        inspect.Parameter(name, keyword, default=default, annotation=float) for name, default, _ in core_params(cls)
    ]
    assert list(inspect.signature(cls).parameters.values()) == want
    assert list(inspect.signature(cls.__init__).parameters)[1:] == [p.name for p in want]


def _static_constructors() -> dict:
    """Each built-in class's ``__init__`` as models.py declares it for type checkers (under
    ``if TYPE_CHECKING``): ``{class: [(name, default source), ...]}``."""
    import ast
    from pathlib import Path

    tree = ast.parse((Path(sr.models.__file__)).read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and any(getattr(b, "id", "") == "BuiltinModel" for b in node.bases):
            for stmt in node.body:
                if isinstance(stmt, ast.If) and getattr(stmt.test, "id", "") == "TYPE_CHECKING":
                    init = next(f for f in stmt.body if isinstance(f, ast.FunctionDef) and f.name == "__init__")
                    args = init.args.args[1:]
                    out[node.name] = [(a.arg, ast.unparse(d)) for a, d in zip(args, init.args.defaults)]
    return out


def test_type_checkers_see_the_cores_names_and_no_second_copy_of_the_defaults():
    static = _static_constructors()
    assert set(static) == set(_core.PLANT_PARAMS)
    for kind, params in _core.PLANT_PARAMS.items():
        assert static[kind] == [(name, "...") for name, _, _ in params], kind


@pytest.mark.parametrize("cls", MODELS)
def test_a_plant_built_with_defaults_has_the_cores_defaults_in_order(cls):
    defaults = [(name, default) for name, default, _ in core_params(cls)]
    assert list(cls().params.items()) == defaults
    values = scaled(cls)
    names = [name for name, _ in defaults]
    assert cls(*values).params == dict(zip(names, values)), "positional values, in declaration order"
    assert cls(**dict(zip(names, values))) == cls(*values)
    with pytest.raises(TypeError, match="too many positional arguments"):
        cls(*values, 1.0)


@pytest.mark.parametrize("cls", MODELS)
def test_the_docstring_lists_exactly_the_parameters_with_the_cores_defaults(cls):
    doc = cls.__doc__
    assert doc.count("\nParameters\n----------\n") == 1
    section = doc.split("\nParameters\n----------\n")[1].split("\n\n")[0]
    want = []
    for name, default, text in core_params(cls):
        want.append(f"{name} : float, default {default!r}")
        want.extend(f"    {line}" for line in plain(text).splitlines())
    assert section.splitlines() == want
    # Where numpydoc has it: after the description, before Raises and Examples.
    assert doc.index("\nParameters\n") < doc.index("\nRaises\n") < doc.index("\nExamples\n")


@pytest.mark.parametrize("cls", MODELS)
def test_a_misspelt_keyword_is_refused_with_the_names_there_are(cls):
    names = [name for name, _, _ in core_params(cls)]
    for name in names:
        with pytest.raises(ArgumentTypeError) as e:
            cls(**{name + "_": 1.0})
        assert str(e.value).startswith(
            f"{cls.__name__} has no parameter '{name}_'; its parameters are {', '.join(names)}"
        )
        assert f"'{name}'" in str(e.value).split("did you mean")[1]
        assert e.value.name == name + "_"


@pytest.mark.parametrize("cls", MODELS)
def test_pickle_repr_and_with_params_keep_the_class_and_its_values(cls):
    names = [name for name, _, _ in core_params(cls)]
    plant = cls(*scaled(cls))
    back = pickle.loads(pickle.dumps(plant))
    assert type(back) is cls and back == plant and list(back.params.items()) == list(plant.params.items())
    assert repr(plant) == f"{cls.__name__}(" + ", ".join(f"{n}={v!r}" for n, v in plant.params.items()) + ")"
    changed = cls().with_params(**{names[-1]: plant.params[names[-1]]})
    assert type(changed) is cls and changed.params[names[-1]] == plant.params[names[-1]]


def test_a_subclass_of_a_builtin_keeps_its_constructor_and_kind():
    class MyShip(sr.models.ShipCourse):
        """A ship of the user's own."""

    ship = MyShip(K=0.07)
    assert ship.params == sr.models.ShipCourse(K=0.07).params and repr(ship).startswith("ShipCourse(")
    assert inspect.signature(MyShip) == inspect.signature(sr.models.ShipCourse)
    assert MyShip.__doc__ == "A ship of the user's own."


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
