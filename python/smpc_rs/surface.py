"""Choosing the sliding surface (6) from the poles of its error dynamics."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Union

import numpy as np

from . import _args
from ._keywords import keywords_checked
from .exceptions import ParameterError

__all__ = ["surface_from_poles"]


@keywords_checked
def surface_from_poles(poles: Sequence[Union[complex, float]]) -> list[float]:
    """The sliding surface (6) whose error dynamics have the given poles.

    Returns the ``Lambda = [lambda_1 .. lambda_{r-1}]`` whose
    ``H(z) = z^{r-1} + lambda_{r-1} z^{r-2} + ... + lambda_1`` (eq. (3)) has the given
    roots: on ``s = 0`` the tracking error then decays like these poles. A real pole ``p``
    at the sampling period ``ts`` is the time constant ``-ts / ln p``, so
    ``surface_from_poles([exp(-ts / tau)])`` gives an error time constant ``tau``.

    Parameters
    ----------
    poles : sequence of float or complex
        ``r - 1`` poles, real or in complex-conjugate pairs, each strictly inside the unit
        circle. ``[]`` gives the ``r = 1`` surface ``s = y - y_d``.

    Returns
    -------
    list of float
        ``Lambda``, the ``lam`` argument of ``SMPC`` (``lambda_1`` first).

    Raises
    ------
    ArgumentTypeError
        If a pole is not a real or complex number.
    ParameterError
        If a pole is not finite, not inside the unit circle, or complex without its conjugate.

    Examples
    --------
    >>> import math
    >>> import smpc_rs as sr
    >>> sr.surface_from_poles([0.5, 0.4])  # H(z) = (z - 0.5)(z - 0.4) = z^2 - 0.9 z + 0.2
    [0.2, -0.9]
    >>> lam = sr.surface_from_poles([math.exp(-0.1 / 20.0)])  # a 20 s time constant at ts = 0.1 s
    >>> ctrl = sr.SMPC(lam=lam, gamma=0.0, sigma=0.5)
    >>> round(ctrl.lam[0], 6)
    -0.995012
    """
    if not _args.is_collection(poles):
        raise _args.wrong_type("poles", "a sequence of real or complex numbers", poles)
    values = []
    for i, p in enumerate(poles):
        if isinstance(p, bool) or not isinstance(p, numbers.Number):
            raise _args.wrong_type(f"poles[{i}]", "a real or complex number", p)
        values.append(complex(p))
    z = np.array(values, dtype=complex)
    for i, p in enumerate(z):
        if not np.isfinite(p):
            raise _args.out_of_range(f"poles[{i}]", "a finite number", p)
        if abs(p) >= 1:
            raise ParameterError(
                f"poles[{i}] = {p} has |z| = {abs(p):.6g}, but every pole must lie strictly inside the unit circle",
                f"poles[{i}]",
                "strictly inside the unit circle (|z| < 1)",
                p,
            )
    for i, p in enumerate(z):
        if p.imag != 0 and np.sum(np.isclose(z, p.conjugate(), rtol=0, atol=1e-12)) != np.sum(
            np.isclose(z, p, rtol=0, atol=1e-12)
        ):
            raise ParameterError(
                f"poles[{i}] = {p} has no complex-conjugate partner, so Lambda would not be real",
                f"poles[{i}]",
                "real, or complex with its conjugate also in poles",
                p,
            )
    coeffs = np.real_if_close(np.poly(z), tol=1e6) if z.size else np.array([1.0])
    coeffs = np.real(coeffs)
    # np.poly gives [1, c_{m-1}, ..., c_0] (highest power first); Lambda lists lambda_1 = c_0 first.
    return [float(c) for c in coeffs[1:][::-1]]
