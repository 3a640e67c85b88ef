"""Plant uncertainty for ``monte_carlo`` and ``sweep``: each run draws its true
plant parameters by name; the controller keeps the nominal model. A bare float
``rel`` means ``Uniform(rel)``. Draws are pure functions of ``(seed, run)``.

The core reads each distribution's fields (the attributes its constructor sets)
directly: each class is one variant of the core's ``Uncertainty``
(``src/python/specs.rs``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Union

from . import _args
from ._keywords import keywords_checked

__all__ = ["Uncertainty", "Uniform", "Normal", "Choice", "as_uncertainty"]


class Uncertainty:
    """Base class: how one plant parameter is drawn per run."""

    def _values(self) -> list[float]:
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and self._values() == other._values()  # type: ignore[attr-defined, unused-ignore]

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(self._values())))


class Uniform(Uncertainty):
    """A parameter drawn uniformly within ``±rel`` of its nominal value: ``p * (1 + rel * U(-1, 1))``.

    A bare float in ``uncertainty={"K": 0.2}`` is ``Uniform(0.2)``. A draw keeps ``p``'s sign.

    Parameters
    ----------
    rel : float
        The relative half-width, in ``[0, 1)`` (10 % is 0.1); a study refuses ``rel >= 1``,
        which draws ``p`` as zero or of the other sign.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> mc = sr.monte_carlo(sr.models.ShipCourse(), sr.SMPC(lam=[-0.5]), 10, 1000, uncertainty={"K": 0.2})
    >>> bool(abs(mc.params["K"] / 0.063 - 1).max() <= 0.2)
    True
    """

    @keywords_checked
    def __init__(self, rel: float) -> None:
        self.rel = _args.real("Uniform.rel", rel)

    def _values(self) -> list[float]:
        return [self.rel]

    def __repr__(self) -> str:
        return f"Uniform({self.rel!r})"


class Normal(Uncertainty):
    """A parameter drawn normally around its nominal value: ``p * (1 + rel_std * N(0, 1))``.

    A draw outside the parameter's range stops that run; a draw of the other sign
    (probability ``Phi(-1 / rel_std)``: 3e-7 at 0.2) of a parameter without a range runs as
    drawn.

    Parameters
    ----------
    rel_std : float
        The relative standard deviation, in ``[0, 1)`` (a study refuses 1 or more, which
        changes ``p``'s sign in 16 % of runs or more).
    """

    @keywords_checked
    def __init__(self, rel_std: float) -> None:
        self.rel_std = _args.real("Normal.rel_std", rel_std)

    def _values(self) -> list[float]:
        return [self.rel_std]

    def __repr__(self) -> str:
        return f"Normal({self.rel_std!r})"


class Choice(Uncertainty):
    """A parameter drawn from given absolute values, each equally likely.

    Parameters
    ----------
    values : sequence of float
        The values.
    """

    @keywords_checked
    def __init__(self, values: Sequence[float]) -> None:
        if not _args.is_collection(values):
            raise _args.wrong_type("Choice.values", "a sequence of real numbers", values)
        self.values = [_args.real(f"Choice.values[{i}]", v) for i, v in enumerate(values)]

    def _values(self) -> list[float]:
        return list(self.values)

    def __repr__(self) -> str:
        return f"Choice({self.values!r})"


@keywords_checked
def as_uncertainty(value: Union[float, Uncertainty], name: str = "uncertainty level") -> Uncertainty:
    """A distribution stays as it is; a float ``rel`` is ``Uniform(rel)`` (``name`` is the argument, for errors)."""
    if isinstance(value, Uncertainty):
        return value
    if not _args.is_real(value):
        raise _args.wrong_type(name, "a real number or an smpc_rs.uncertainty distribution", value)
    return Uniform(_args.real(name, value))
