"""Choosing the sliding surface (6) from the poles of its error dynamics."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Union

import numpy as np

__all__ = ["surface_from_poles"]


def surface_from_poles(poles: Sequence[Union[complex, float]]) -> list[float]:
    """The ``Lambda = [lambda_1 .. lambda_{r-1}]`` whose ``H(z) = z^{r-1} + lambda_{r-1} z^{r-2}
    + ... + lambda_1`` (eq. (3)) has the given roots: on ``s = 0`` the tracking error then
    decays like these poles. Give ``r - 1`` poles, real or in complex-conjugate pairs, all
    strictly inside the unit circle; ``[]`` gives the ``r = 1`` surface ``s = y - y_d``."""
    values = []
    for i, p in enumerate(poles):
        if isinstance(p, bool) or not isinstance(p, numbers.Number):
            raise TypeError(f"poles[{i}] must be a real or complex number, got {type(p).__name__}")
        values.append(complex(p))
    z = np.array(values, dtype=complex)
    if not np.all(np.isfinite(z)):
        raise ValueError("poles must be finite")
    for i, p in enumerate(z):
        if abs(p) >= 1:
            raise ValueError(
                f"poles[{i}] = {p} has |z| = {abs(p):.6g}, but every pole must lie strictly inside the unit circle"
            )
    for i, p in enumerate(z):
        if p.imag != 0 and np.sum(np.isclose(z, p.conjugate(), rtol=0, atol=1e-12)) != np.sum(
            np.isclose(z, p, rtol=0, atol=1e-12)
        ):
            raise ValueError(f"poles[{i}] = {p} has no complex-conjugate partner, so Lambda would not be real")
    coeffs = np.real_if_close(np.poly(z), tol=1e6) if z.size else np.array([1.0])
    coeffs = np.real(coeffs)
    # np.poly gives [1, c_{m-1}, ..., c_0] (highest power first); Lambda lists lambda_1 = c_0 first.
    return [float(c) for c in coeffs[1:][::-1]]
