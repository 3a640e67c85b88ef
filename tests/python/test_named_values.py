"""The normal form derived through named intermediate values (docs/theory.md 12.5): `let`
chains that double when written out derive in linear size, their derived models equal
plain NumPy oracles (the chain iterated in a loop, derivatives by the complex step, the
update map iterated), and naming every value gives the same model as full substitution."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from test_statespace import DISCRETE, pendulum, ship_ode, ship_with_gear, states

import smpc_rs as sr
from smpc_rs import _tape
from smpc_rs.models import StateSpace
from smpc_rs.zero_dynamics import invariant_zeros

DEPTH = 30
"""Entries of the chain: written out, the last one would be 2^30 terms."""
C = 1e-3


def chain_lets(depth: int, base: str, step: str = "0.5*{a}^2 + {a}") -> dict[str, str]:
    """``a0 = base``, ``a_i = step(a_(i-1))`` (by default ``0.5 a_(i-1)^2 + a_(i-1)``): each
    entry reads the one before twice."""
    lets = {"a0": base}
    for i in range(1, depth + 1):
        lets[f"a{i}"] = step.format(a=f"a{i - 1}")
    return lets


def chain(z, depth: int = DEPTH):
    """The chain's last value, iterated (NumPy or complex arithmetic)."""
    for _ in range(depth):
        z = 0.5 * z * z + z
    return z


def dchain(z: float, depth: int = DEPTH) -> float:
    """``d chain / dz`` by the complex step (exact to rounding, no cancellation)."""
    h = 1e-30
    return chain(complex(z, h), depth).imag / h


def small_states(rng: np.random.Generator, n: int, count: int = 12) -> np.ndarray:
    """States where the chain stays moderate (|z| < 0.05: the 30th entry is below 1e3)."""
    return rng.uniform(-0.05, 0.05, (count, n))


def test_a_let_chain_derives_the_continuous_normal_form_of_relative_degree_two():
    T, K, ts = 100.0, 0.06, 0.1
    p = StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", f"(K*u - r - {C}*a{DEPTH} + {C}*sin(a{DEPTH})*u)/T"),
        ts=ts,
        params={"T": T, "K": K},
        let=chain_lets(DEPTH, "r"),
        method="euler",
    )
    assert p.r == 2
    nf = p.normal_form()
    assert nf.let and len(nf.let) < 4 * DEPTH  # named values, linear in the depth
    assert len(str(nf)) < 10_000
    for psi, r in small_states(np.random.default_rng(1), 2):
        x = [psi, r]
        y2_rest = (-r - C * chain(r)) / T  # y'' at u = d = 0
        f = psi + 2 * ts * r + ts**2 * y2_rest
        g = ts**2 * (K + C * math.sin(chain(r))) / T
        np.testing.assert_allclose(p.xi_from_state(x), [psi, psi + ts * r], rtol=1e-14)
        got = p.drift_gain(p.xi_from_state(x), x)
        assert got == pytest.approx((f, g), rel=1e-12, abs=1e-15)
        # The true plant's equations (the user's let values, in the core) too.
        assert p.dynamics(x, 0.2) == pytest.approx([r, (0.2 * K - r - C * chain(r) + C * math.sin(chain(r)) * 0.2) / T])


def test_a_let_chain_through_the_lie_derivatives_of_relative_degree_three():
    # The chain in the yaw rate's equation of the ship with a steering gear: y''' needs
    # d(chain)/dr, by the chain rule through the named values.
    T, K, Tr, ts = 100.0, 0.06, 2.0, 0.1
    p = StateSpace(
        ("psi", "r", "delta"),
        "psi",
        rhs=("r", f"(K*delta - r - {C}*a{DEPTH})/T", "(u - delta)/Tr"),
        ts=ts,
        params={"T": T, "K": K, "Tr": Tr},
        let=chain_lets(DEPTH, "r"),
        method="euler",
    )
    assert p.r == 3
    for psi, r, delta in small_states(np.random.default_rng(2), 3):
        x = [psi, r, delta]
        y2 = (K * delta - r - C * chain(r)) / T
        # y''' = (dy''/dr) r' + (dy''/ddelta) delta', at u = 0.
        y3_rest = (-(1 + C * dchain(r)) / T) * y2 + (K / T) * (-delta / Tr)
        xi = [psi, psi + ts * r, psi + 2 * ts * r + ts**2 * y2]
        f = psi + 3 * ts * r + 3 * ts**2 * y2 + ts**3 * y3_rest
        g = ts**3 * K / (T * Tr)
        np.testing.assert_allclose(p.xi_from_state(x), xi, rtol=1e-13, atol=1e-16)
        assert p.drift_gain(xi, x) == pytest.approx((f, g), rel=1e-11, abs=1e-16)


def update(x, u):
    """The discrete map of the test below, in plain Python."""
    x1, x2, x3 = x
    return [x1 + 0.1 * x2 + C * math.sin(chain(x1)), x2 + 0.1 * x3, x3 + 0.1 * (u - C * chain(x1))]


def test_a_let_chain_through_the_compositions_of_a_discrete_map():
    # y(k+3) = h(F_0(F_0(F(x, u)))): the chain read at three predicted states.
    p = StateSpace(
        ("x1", "x2", "x3"),
        "x1",
        update=(f"x1 + 0.1*x2 + {C}*sin(a{DEPTH})", "x2 + 0.1*x3", f"x3 + 0.1*(u - {C}*a{DEPTH})"),
        ts=0.1,
        let=chain_lets(DEPTH, "x1"),
    )
    assert p.r == 3
    assert p.normal_form().let
    for x in small_states(np.random.default_rng(3), 3):
        ys0 = [x[0]]
        at = list(x)
        for _ in range(3):
            at = update(at, 0.0)
            ys0.append(at[0])
        y3_with_u = update(update(update(list(x), 1.0), 0.0), 0.0)[0]
        np.testing.assert_allclose(p.xi_from_state(x), ys0[:3], rtol=1e-12, atol=1e-15)
        f, g = p.drift_gain(ys0[:3], x)
        assert f == pytest.approx(ys0[3], rel=1e-12, abs=1e-15)
        assert g == pytest.approx(y3_with_u - ys0[3], rel=1e-9)


def test_a_chained_plant_runs_in_closed_loop_and_copies():
    # A chain that grows slowly (the transient's yaw rates stay far from its overflow).
    p = StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", f"(K*u - r - a{DEPTH})/T"),
        ts=0.1,
        params={"T": 100.0, "K": 0.06},
        let=chain_lets(DEPTH, "r", "{a} + 0.01*{a}^2"),
        method="euler",
    )
    ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    res = sr.simulate(p, ctrl, 3000, reference=0.02, x0=[0.0, 0.0])
    assert abs(res.y[-1] - 0.02) < 1e-6
    again = sr.simulate(pickle.loads(pickle.dumps(p)), ctrl, 3000, reference=0.02, x0=[0.0, 0.0])
    assert np.array_equal(res.u, again.u)
    # The zero dynamics (none here: r = n) and an internal state's, through the names.
    assert sr.analysis.zero_dynamics(p, [0.0, 0.0]).eigenvalues.size == 0


def test_zero_dynamics_through_named_values_equal_finite_differences():
    # The steering-gear ship with its output the rudder's: y = delta, r = 1, two zeros.
    p = StateSpace(
        ("psi", "r", "delta"),
        "delta",
        rhs=("r", f"(K*delta - r - {C}*a{DEPTH})/T", "(u - delta)/Tr"),
        ts=0.1,
        params={"T": 100.0, "K": 0.06, "Tr": 2.0},
        let=chain_lets(DEPTH, "r"),
        method="euler",
    )
    assert p.r == 1
    x_eq = np.zeros(3)
    zd = sr.analysis.zero_dynamics(p, x_eq, 0.0)
    # A by central differences of the core's F; b, c exact (linear in u, y = delta).
    h = 1e-6
    A = np.column_stack(
        [
            (np.array(p.dynamics(x_eq + h * e, 0.0)) - np.array(p.dynamics(x_eq - h * e, 0.0))) / (2 * h)
            for e in np.eye(3)
        ]
    )
    b, c = np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0])
    want = np.sort_complex(invariant_zeros(A, b, c))
    np.testing.assert_allclose(np.sort_complex(zd.eigenvalues), want, rtol=1e-6, atol=1e-9)


def test_too_many_named_values_is_a_parameter_error():
    # Every value named (limit 0), a chain over all three states in two equations of a
    # plant of relative degree 3: 136 values, more than the core's 128 slots.
    lets = chain_lets(31, "r + psi*delta")
    rhs = ("r", f"(K*delta - r - {C}*a31)/T", f"(u - delta - {C}*a31)/Tr")
    build = lambda: StateSpace(  # noqa: E731
        ("psi", "r", "delta"), "psi", rhs=rhs, ts=0.1, params={"T": 100.0, "K": 0.06, "Tr": 2.0}, let=lets
    )
    with pytest.raises(sr.ParameterError, match="at most 128 named values") as err:
        named_everywhere(build)
    assert err.value.name == "StateSpace derived intermediates" and err.value.value == 136
    assert build().r == 3  # with the default limit: fewer names, derived


# ---------------------------------------------------------------------------------------
# Naming every value is full substitution


def named_everywhere(build):
    """``build()`` with every derived value named (the tape's limit 0)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_tape, "INLINE_LIMIT", 0)
        return build()


PLANTS = {
    "ship euler": lambda: ship_ode("euler"),
    "ship rk4": lambda: ship_ode("rk4"),
    "steering gear": ship_with_gear,
    "pendulum": lambda: pendulum("rk4"),
    "unmatched d": lambda: StateSpace(
        ("p", "v"), "p", rhs=("v + d", "-p - 0.3*v^3 + (1 + 0.2*p^2)*u"), ts=0.05, method="euler"
    ),
    "lets": lambda: StateSpace(
        ("psi", "r"),
        "psi",
        rhs=("r", "(K*(u - d) - damping)/T"),
        let=[("cube", "r^3"), ("damping", "r + alpha*cube")],
        ts=0.1,
        params={"T": 114.64, "K": 0.063, "alpha": 30.0},
    ),
    **{
        f"discrete r={case[4]}": (
            lambda case=case: StateSpace(case[0], case[0][0], update=case[1], ts=0.05, params=case[3])
        )
        for case in DISCRETE
    },
}


@pytest.mark.parametrize("name", PLANTS)
def test_naming_every_value_derives_the_same_model(name):
    plain = PLANTS[name]()
    named = named_everywhere(PLANTS[name])
    assert not plain.normal_form().let  # small models: written out, as before
    assert named.normal_form().let
    assert (named.r, named.normal_form().matched) == (plain.r, plain.normal_form().matched)
    for x in states(np.random.default_rng(4), plain.n):
        xi = plain.xi_from_state(x)
        np.testing.assert_allclose(named.xi_from_state(x), xi, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(named.drift_gain(xi, x), plain.drift_gain(xi, x), rtol=1e-11, atol=1e-14)
    lam = {1: [], 2: [-0.5], 3: [0.25, -1.0]}[plain.r]  # H(z) = z - 0.5, (z - 0.5)^2
    ctrl = sr.SMPC(lam=lam, gamma=0.0, sigma=0.5)
    runs = [sr.simulate(p, ctrl, 200, reference=0.05, x0=[0.01] * p.n) for p in (plain, named)]
    # Rounding apart (the same arithmetic grouped otherwise), relative to the run's largest input.
    for signal in ("u", "y"):
        a, b = getattr(runs[1], signal), getattr(runs[0], signal)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
