"""Disturbance processes for ``simulate``, ``monte_carlo`` and ``sweep``.

Every random draw is a pure function of ``(seed, run, step)``: run ``i`` sees the
same disturbance whatever the batch, thread count or ``first_run`` split. A
disturbance is a process or a sum of processes (``a + b``); each term enters

- ``"matched"`` (default): the plant's disturbance input, ``x_r(k+1) += disturbance_gain * d(k)``;
- ``("x", i)``: unmatched, ``x_i(k+1) += d(k)`` for ``1 <= i < r``;
- ``("eta", i)``: unmatched, ``eta_i(k+1) += d(k)`` for ``1 <= i <= eta_dim``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from collections.abc import Sequence as Seq
from typing import Any, Optional, Union

import numpy as np

from ._simulate import _vector

__all__ = [
    "Disturbance",
    "Constant",
    "Gaussian",
    "Uniform",
    "Sine",
    "RandomWalk",
    "Sequence",
    "Sum",
    "as_disturbance",
]

ChannelLike = Union[str, tuple[str, int]]


def _channel(channel: ChannelLike) -> tuple[str, int]:
    if channel == "matched":
        return ("matched", 0)
    if (
        isinstance(channel, tuple)
        and len(channel) == 2
        and channel[0] in ("x", "eta")
        and isinstance(channel[1], numbers.Integral)
        and channel[1] >= 1
    ):
        return (channel[0], int(channel[1]))
    raise ValueError(f"channel must be 'matched', ('x', i) or ('eta', i) with i >= 1, got {channel!r}")


def _real(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{owner}.{name} must be a real number, got {type(value).__name__}")
    return float(value)


class Disturbance:
    """Base class: a sum of terms, each a process entering one channel."""

    def _terms(self) -> list[tuple[str, list[float], str, int]]:
        raise NotImplementedError

    def __add__(self, other: Disturbance) -> Sum:
        if not isinstance(other, Disturbance):
            return NotImplemented
        return Sum([self, other])


class _Process(Disturbance):
    _kind: str

    def __init__(self, channel: ChannelLike) -> None:
        self.channel = _channel(channel)

    def _values(self) -> list[float]:
        raise NotImplementedError

    def _terms(self) -> list[tuple[str, list[float], str, int]]:
        return [(self._kind, self._values(), *self.channel)]

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if k != "channel")
        ch = "" if self.channel == ("matched", 0) else f", channel={self.channel!r}"
        return f"{type(self).__name__}({fields}{ch})"


class Constant(_Process):
    """``d(k) = value``."""

    _kind = "constant"

    def __init__(self, value: float, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.value = _real("Constant", "value", value)

    def _values(self) -> list[float]:
        return [self.value]


class Gaussian(_Process):
    """White Gaussian noise, fresh every step: ``d(k) = mean + std * n(k)``, ``n ~ N(0, 1)``."""

    _kind = "gaussian"

    def __init__(self, mean: float = 0.0, std: float = 1.0, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.mean = _real("Gaussian", "mean", mean)
        self.std = _real("Gaussian", "std", std)

    def _values(self) -> list[float]:
        return [self.mean, self.std]


class Uniform(_Process):
    """White uniform noise on ``[low, high)``, fresh every step."""

    _kind = "uniform"

    def __init__(self, low: float, high: float, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.low = _real("Uniform", "low", low)
        self.high = _real("Uniform", "high", high)

    def _values(self) -> list[float]:
        return [self.low, self.high]


class Sine(_Process):
    """``d(k) = amplitude * sin(2 pi k / period + phase)``, ``period`` in steps.
    ``phase=None`` draws a phase uniformly in ``[0, 2 pi)`` for each run."""

    def __init__(
        self, amplitude: float, period: float, phase: Optional[float] = None, channel: ChannelLike = "matched"
    ) -> None:
        super().__init__(channel)
        self.amplitude = _real("Sine", "amplitude", amplitude)
        self.period = _real("Sine", "period", period)
        self.phase = None if phase is None else _real("Sine", "phase", phase)

    @property
    def _kind(self) -> str:  # type: ignore[override]
        return "sine_random_phase" if self.phase is None else "sine"

    def _values(self) -> list[float]:
        head = [self.amplitude, self.period]
        return head if self.phase is None else head + [self.phase]


class RandomWalk(_Process):
    """``d(0) = 0``, ``d(k+1) = clip(d(k) + step_std * n(k), -bound, bound)``."""

    _kind = "random_walk"

    def __init__(self, step_std: float, bound: float = math.inf, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.step_std = _real("RandomWalk", "step_std", step_std)
        self.bound = _real("RandomWalk", "bound", bound)

    def _values(self) -> list[float]:
        return [self.step_std, self.bound]


class Sequence(_Process):
    """The same samples ``d(0), d(1), ...`` for every run (at least ``steps`` of them)."""

    _kind = "sequence"

    def __init__(self, values: Any, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.values = _vector("Sequence", values, "a 1-D array of floats")

    def _values(self) -> list[float]:
        return self.values.tolist()

    def __repr__(self) -> str:
        return f"Sequence(<{self.values.size} samples>)"


class Sum(Disturbance):
    """The sum of several disturbances (also written ``a + b``)."""

    def __init__(self, parts: Iterable[Disturbance]) -> None:
        self.parts: list[Disturbance] = []
        for p in parts:
            if not isinstance(p, Disturbance):
                raise TypeError(f"Sum takes disturbances, got {type(p).__name__}")
            self.parts.extend(p.parts if isinstance(p, Sum) else [p])

    def _terms(self) -> list[tuple[str, list[float], str, int]]:
        return [t for p in self.parts for t in p._terms()]

    def __repr__(self) -> str:
        return " + ".join(map(repr, self.parts)) or "Sum([])"


def as_disturbance(value: Union[float, Seq[float], np.ndarray, Disturbance]) -> Disturbance:
    """A float is a ``Constant``, an array a ``Sequence``; a disturbance stays as it is."""
    if isinstance(value, Disturbance):
        return value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return Constant(float(value))
    try:
        return Sequence(value)
    except TypeError as exc:
        raise TypeError(
            f"disturbance must be a float, a 1-D array or an smpc_rs.disturbance process, got {type(value).__name__}"
        ) from exc
