"""What an error reports: integers exactly (run indices past 2**53 included), a bad
Expression parameter name as a ParameterError naming it, and an ExpressionError whose
``position`` indexes its ``expression``."""

import pickle

import pytest

import smpc_rs as sr
from smpc_rs import _core

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5])
U64_MAX = 2**64 - 1


def raised(call, cls):
    with pytest.raises(cls) as info:
        call()
    return info.value


@pytest.mark.parametrize(
    "call, name, message, value",
    [
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, first_run=U64_MAX),
            "first_run",
            "first_run must be such that first_run + runs fits in 64 bits, got 18446744073709551615",
            U64_MAX,
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 4, first_run=2**64 - 3),
            "first_run",
            "first_run must be such that first_run + runs fits in 64 bits, got 18446744073709551613",
            2**64 - 3,
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, record=[2**53 + 1]),
            "record",
            "record must be run indices in [first_run, first_run + runs) = [0, 2), got 9007199254740993",
            2**53 + 1,
        ),
        (
            lambda: sr.monte_carlo(SHIP, CTRL, 10, 2, first_run=U64_MAX - 5, record=[U64_MAX - 1]),
            "record",
            "record must be run indices in [first_run, first_run + runs) = "
            "[18446744073709551610, 18446744073709551612), got 18446744073709551614",
            U64_MAX - 1,
        ),
    ],
)
def test_integers_are_reported_exactly(call, name, message, value):
    err = raised(call, sr.ParameterError)
    assert (err.name, str(err)) == (name, message)
    assert type(err.value) is int and err.value == value
    again = pickle.loads(pickle.dumps(err))
    assert (str(again), again.value) == (message, value)


def test_core_integer_checks_report_integers():
    # The core's own checks (the Python layer checks these first for users): each
    # reports the integer it was given, as an int.
    args = _core_monte_carlo_args(runs=0)
    err = raised(lambda: _core.monte_carlo(**args, check_only=True), sr.ParameterError)
    assert (str(err), err.value, type(err.value)) == ("runs must be an integer >= 1, got 0", 0, int)
    err = raised(lambda: sr.SMPC(lam=[-0.5], horizon=2**62), ValueError)
    assert "got 4611686018427387904" in str(err)
    err = raised(lambda: sr.models.Expression(0, 0, f="1", g="1"), ValueError)
    assert str(err) == "r must be an integer >= 1, got 0"


def _core_monte_carlo_args(**changes):
    from smpc_rs._montecarlo import check_monte_carlo

    args = check_monte_carlo(SHIP, CTRL, 10, 1)
    args.update(changes)
    return args


@pytest.mark.parametrize(
    "bad, allowed",
    [
        ("x1", "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"),
        ("eta12", "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"),
        ("pi", "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"),
        ("2a", "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"),
        ("a b", "keyed by identifiers other than pi, e and the state names x<i>, eta<i>"),
    ],
)
def test_a_bad_expression_parameter_name_is_a_parameter_error(bad, allowed):
    err = raised(lambda: sr.models.Expression(2, 0, f="x1", g="1", params={bad: 1.0}), sr.ParameterError)
    assert (err.name, err.allowed, err.value) == ("params", allowed, f'"{bad}"')
    assert str(err) == f'params must be {allowed}, got "{bad}"'


def test_a_parameter_name_given_twice_is_a_parameter_error():
    # A dict cannot hold a name twice; the core's constructor takes pairs.
    err = raised(
        lambda: _core.Plant.expression(2, 0, "a*x1", "1", [], "1", [("a", 1.0), ("b", 2.0), ("a", 3.0)]),
        sr.ParameterError,
    )
    assert (err.name, err.allowed, err.value) == ("params", "keyed by distinct names", '"a" twice')
    assert str(err) == 'params must be keyed by distinct names, got "a" twice'


def test_an_expression_error_keeps_the_whole_expression():
    src = "x1 + " * 40 + "y + x2"  # 206 characters, the unknown name at 200
    err = raised(lambda: sr.models.Expression(2, 0, f=src, g="1"), sr.ExpressionError)
    assert err.expression == src and err.position == 200 and err.expression[err.position :].startswith("y")
    assert err.problem.startswith('unknown name "y"')
    # the message shows the characters within 30 of the position
    assert str(err) == f'f = "...{src[170:]}": at position 200: {err.problem}'
    again = pickle.loads(pickle.dumps(err))
    assert (again.expression, again.position, str(again)) == (src, 200, str(err))


def test_an_expression_error_position_counts_characters():
    # Non-ASCII before the problem: the position is a character index, as Python's str has.
    src = "1 + " * 30 + "x1 * \u00e9"
    err = raised(lambda: sr.models.Expression(2, 0, f=src, g="1"), sr.ExpressionError)
    assert err.expression == src and err.expression[err.position] == "\u00e9"
