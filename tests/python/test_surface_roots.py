"""``surface_roots()``: the roots of every H(z) the constructor accepts (the QR iteration's
stalls on ``z^m + a`` returned no roots before), computed without the GIL."""

import numpy as np
import pytest
from ticker import longest_pause

import smpc_rs as sr


@pytest.mark.parametrize("m, a", [(2, 0.5), (3, -0.5), (4, 0.25), (32, 0.5), (64, 0.5), (64, -0.9)])
def test_the_roots_of_z_to_the_m_plus_a(m, a):
    # H(z) = z^m + a: lam = [a, 0, ..., 0]; the roots are the m-th roots of -a.
    ctrl = sr.SMPC(lam=[a] + [0.0] * (m - 1))
    roots = np.array([complex(re, im) for re, im in ctrl.surface_roots()])
    assert len(roots) == m
    np.testing.assert_allclose(np.abs(roots), abs(a) ** (1 / m), rtol=1e-13)
    np.testing.assert_allclose(roots**m, -a, atol=1e-12 * m)
    # the m roots are distinct: their arguments are 2 pi / m apart
    angles = np.sort(np.angle(roots))
    np.testing.assert_allclose(np.diff(angles), 2 * np.pi / m, atol=1e-9)


def test_a_polynomial_with_known_roots():
    # H(z) = (z - 0.5)(z + 0.4)(z^2 + 0.25): lam = lambda_1 .. lambda_3, lowest degree first.
    coeffs = np.poly([0.5, -0.4, 0.5j, -0.5j]).real  # highest degree first, monic
    ctrl = sr.SMPC(lam=list(coeffs[::-1][:-1]))
    roots = sorted((round(re, 12), round(im, 12)) for re, im in ctrl.surface_roots())
    assert roots == [(-0.4, 0.0), (0.0, -0.5), (0.0, 0.5), (0.5, 0.0)]


def test_surface_roots_releases_the_gil():
    # z^200 + 0.5: tens of milliseconds to seconds of work. Another thread keeps
    # running meanwhile (with the GIL held it would stall for the whole call).
    ctrl = sr.SMPC(lam=[0.5] + [0.0] * 199)
    roots, took, pause = longest_pause(ctrl.surface_roots)
    assert len(roots) == 200
    # with the GIL held there would be one gap as long as the call
    assert took > 0.02 and pause < 0.5 * took, (took, pause)
