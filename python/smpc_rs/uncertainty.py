"""Plant uncertainty for ``monte_carlo`` and ``sweep``: each run draws its true
plant parameters by name; the controller keeps the nominal model. A bare float
``rel`` means ``Uniform(rel)``. Draws are pure functions of ``(seed, run)``."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any, Union

__all__ = ["Uncertainty", "Uniform", "Normal", "Choice", "as_uncertainty"]


class Uncertainty:
    _kind: str

    def _values(self) -> list[float]:
        raise NotImplementedError

    def _spec(self, name: str) -> tuple[str, str, list[float]]:
        return (name, self._kind, self._values())

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and self._values() == other._values()  # type: ignore[attr-defined, unused-ignore]

    def __hash__(self) -> int:
        return hash((self._kind, tuple(self._values())))


def _real(owner: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{owner} takes a real number, got {type(value).__name__}")
    return float(value)


class Uniform(Uncertainty):
    """``p * (1 + rel * U(-1, 1))``."""

    _kind = "uniform"

    def __init__(self, rel: float) -> None:
        self.rel = _real("Uniform", rel)

    def _values(self) -> list[float]:
        return [self.rel]

    def __repr__(self) -> str:
        return f"Uniform({self.rel!r})"


class Normal(Uncertainty):
    """``p * (1 + rel_std * N(0, 1))`` (a draw outside the parameter's range stops that run)."""

    _kind = "normal"

    def __init__(self, rel_std: float) -> None:
        self.rel_std = _real("Normal", rel_std)

    def _values(self) -> list[float]:
        return [self.rel_std]

    def __repr__(self) -> str:
        return f"Normal({self.rel_std!r})"


class Choice(Uncertainty):
    """One of the given absolute values, each equally likely."""

    _kind = "choice"

    def __init__(self, values: Sequence[float]) -> None:
        self.values = [_real("Choice", v) for v in values]

    def _values(self) -> list[float]:
        return list(self.values)

    def __repr__(self) -> str:
        return f"Choice({self.values!r})"


def as_uncertainty(value: Union[float, Uncertainty]) -> Uncertainty:
    if isinstance(value, Uncertainty):
        return value
    return Uniform(_real("uncertainty level", value))
