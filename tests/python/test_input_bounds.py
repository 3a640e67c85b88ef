"""Large but valid inputs are accepted with exact results; over-large ones are refused
quickly with a short message that names the argument and the bound."""

import time

import numpy as np
import pytest

import smpc_rs as sr


def test_a_sum_of_integer_powers_needs_a_stack_of_two():
    # `x1^2` is computed in place: 31 (or 500) terms do not nest.
    for terms in (31, 500):
        plant = sr.models.Expression(1, 0, f="+".join(["x1^2"] * terms), g="1")
        x = 0.3
        want = 0.0
        for i in range(terms):
            want = x * x if i == 0 else want + x * x
        assert plant.drift_gain([x])[0] == want
    # a stack of 33 is still refused, naming it
    deep = "x1+(" * 33 + "x1" + ")" * 33
    with pytest.raises(ValueError, match=r"nests too deeply \(needs a stack of 33, at most 32\)"):
        sr.models.Expression(1, 0, f=deep, g="1")


def test_an_over_long_lam_is_refused_at_once():
    start = time.perf_counter()
    with pytest.raises(ValueError) as info:
        sr.SMPC(lam=[1.5] + [0.0] * 2999)
    assert time.perf_counter() - start < 1.0
    assert str(info.value) == "lam has length 3000, but lam may have at most 1024 entries (relative degree r <= 1025)"


def test_a_long_lam_that_is_not_schur_gets_a_short_message_quickly():
    start = time.perf_counter()
    with pytest.raises(ValueError) as info:
        sr.SMPC(lam=[1.5] + [0.0] * 1023)
    assert time.perf_counter() - start < 1.0
    msg = str(info.value)
    assert len(msg) < 350, msg
    assert msg.startswith("lam = [1.5, 0.0, 0.0, 0.0, ..., 0.0, 0.0] (1024 entries) gives H(z) = z^1024 + 0*z^1023 + ")
    assert "which is not Schur: a root lies on or outside the unit circle" in msg


@pytest.mark.parametrize("m", [21, 40, 200, 1024])
def test_high_degree_schur_polynomials_are_accepted(m):
    # H(z) = z^m + 0.5: every root has |z| = 0.5^(1/m) < 1 (the coefficients of the
    # Schur-Cohn recursion underflowed, and this was refused from m = 21 on).
    lam = [0.5] + [0.0] * (m - 1)
    ctrl = sr.SMPC(lam=lam)
    assert ctrl.lam == lam
    if m <= 64:
        moduli = np.abs([complex(re, im) for re, im in ctrl.surface_roots()])
        np.testing.assert_allclose(moduli, 0.5 ** (1 / m), rtol=1e-9)
    with pytest.raises(ValueError, match="not Schur"):
        sr.SMPC(lam=[-1.0] + [0.0] * (m - 1))  # z^m - 1: roots on the circle


def test_short_lam_messages_are_unchanged():
    with pytest.raises(ValueError) as info:
        sr.SMPC(lam=[-1.5])
    assert str(info.value) == (
        "lam = [-1.5] gives H(z) = z - 1.5, which is not Schur: its root z = 1.500000 has |z| = 1.500000, "
        "but every root must lie strictly inside the unit circle (|z| < 1)"
    )
