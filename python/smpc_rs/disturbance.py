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
from collections.abc import Iterable
from collections.abc import Sequence as Seq
from typing import Any, Optional, Union

import numpy as np

from . import _args
from ._keywords import keywords_checked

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


def _channel(channel: ChannelLike) -> ChannelLike:
    """``"matched"``, ``("x", i)`` or ``("eta", i)`` with ``i >= 1`` (the core checks ``i`` against the plant)."""
    if isinstance(channel, str) and channel == "matched":
        return channel
    if (
        isinstance(channel, tuple)
        and len(channel) == 2
        and channel[0] in ("x", "eta")
        and _args.is_integer(channel[1])
        and int(channel[1]) >= 1
    ):
        return (channel[0], int(channel[1]))
    raise _args.out_of_range("channel", "'matched', ('x', i) or ('eta', i) with i >= 1", channel)


class Disturbance:
    """Base class: a process entering one channel, or a ``Sum`` of them.

    The core reads a process's fields (the attributes its constructor sets, and
    ``channel``) directly, so each process class is one variant of the core's
    ``Process`` (``src/python/specs.rs``)."""

    def __add__(self, other: Disturbance) -> Sum:
        if not isinstance(other, Disturbance):
            return NotImplemented
        return Sum([self, other])


class _Process(Disturbance):
    def __init__(self, channel: ChannelLike) -> None:
        self.channel = _channel(channel)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if k != "channel")
        ch = "" if self.channel == "matched" else f", channel={self.channel!r}"
        return f"{type(self).__name__}({fields}{ch})"


class Constant(_Process):
    """A constant disturbance, ``d(k) = value``.

    Parameters
    ----------
    value : float
        The value, in the plant's disturbance units.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).

    Examples
    --------
    >>> import smpc_rs as sr
    >>> sr.disturbance.Constant(0.05) + sr.disturbance.Gaussian(std=0.01)
    Constant(value=0.05) + Gaussian(mean=0.0, std=0.01)
    """

    @keywords_checked
    def __init__(self, value: float, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.value = _args.real("Constant.value", value)


class Gaussian(_Process):
    """White Gaussian noise, fresh every step: ``d(k) = mean + std * n(k)``, ``n ~ N(0, 1)``.

    Parameters
    ----------
    mean : float, default 0.0
        The mean.
    std : float, default 1.0
        The standard deviation, ``>= 0``.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).
    """

    @keywords_checked
    def __init__(self, mean: float = 0.0, std: float = 1.0, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.mean = _args.real("Gaussian.mean", mean)
        self.std = _args.real("Gaussian.std", std)


class Uniform(_Process):
    """White uniform noise on ``[low, high)``, fresh every step.

    Parameters
    ----------
    low, high : float
        The interval, ``low <= high``.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).
    """

    @keywords_checked
    def __init__(self, low: float, high: float, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.low = _args.real("Uniform.low", low)
        self.high = _args.real("Uniform.high", high)


class Sine(_Process):
    """A sinusoid, ``d(k) = amplitude * sin(2 pi k / period + phase)``.

    Parameters
    ----------
    amplitude : float
        The amplitude.
    period : float
        The period in steps (not seconds), ``> 0``.
    phase : float, optional
        The phase (rad); ``None`` draws one uniformly in ``[0, 2 pi)`` for each run.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).
    """

    @keywords_checked
    def __init__(
        self, amplitude: float, period: float, phase: Optional[float] = None, channel: ChannelLike = "matched"
    ) -> None:
        super().__init__(channel)
        self.amplitude = _args.real("Sine.amplitude", amplitude)
        self.period = _args.real("Sine.period", period)
        self.phase = None if phase is None else _args.real("Sine.phase", phase)


class RandomWalk(_Process):
    """A bounded random walk: ``d(0) = 0``, ``d(k+1) = clip(d(k) + step_std * n(k), -bound, bound)``.

    Parameters
    ----------
    step_std : float
        The standard deviation of a step, ``>= 0``.
    bound : float, default inf
        The walk's bound, ``> 0``.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).
    """

    @keywords_checked
    def __init__(self, step_std: float, bound: float = math.inf, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.step_std = _args.real("RandomWalk.step_std", step_std)
        self.bound = _args.real("RandomWalk.bound", bound)


class Sequence(_Process):
    """The same samples ``d(0), d(1), ...`` for every run (at least ``steps`` of them).

    Parameters
    ----------
    values : array_like
        The samples, 1-D.
    channel : {"matched"} or tuple of (str, int), default "matched"
        Where the process enters: the plant's disturbance input (``"matched"``), ``("x", i)``
        (``x_i(k+1)``, ``1 <= i < r``) or ``("eta", i)`` (``eta_i(k+1)``).
    """

    @keywords_checked
    def __init__(self, values: Any, channel: ChannelLike = "matched") -> None:
        super().__init__(channel)
        self.values = _args.vector("Sequence.values", values, "a 1-D array of floats")

    def __repr__(self) -> str:
        return f"Sequence(<{self.values.size} samples>)"


class Sum(Disturbance):
    """The sum of several disturbances (also written ``a + b``).

    Parameters
    ----------
    parts : iterable of Disturbance
        The terms (a ``Sum`` among them is flattened).
    """

    @keywords_checked
    def __init__(self, parts: Iterable[Disturbance]) -> None:
        if not _args.is_collection(parts):
            raise _args.wrong_type("Sum.parts", "a sequence of smpc_rs.disturbance processes", parts)
        self.parts: list[Disturbance] = []
        for p in parts:
            if not isinstance(p, Disturbance):
                raise _args.wrong_type("Sum.parts", "smpc_rs.disturbance processes", p)
            self.parts.extend(p.parts if isinstance(p, Sum) else [p])

    def __repr__(self) -> str:
        return " + ".join(map(repr, self.parts)) or "Sum([])"


@keywords_checked
def as_disturbance(value: Union[float, Seq[float], np.ndarray, Disturbance]) -> Disturbance:
    """A float is a ``Constant``, an array a ``Sequence``; a disturbance stays as it is."""
    if isinstance(value, Disturbance):
        return value
    d = _args.signal("disturbance", value, "a float, a 1-D array or an smpc_rs.disturbance process")
    return Constant(d) if isinstance(d, float) else Sequence(d)
