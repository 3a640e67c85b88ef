"""The exceptions smpc_rs raises.

An input smpc_rs rejects raises one of these; the compiled core's errors are mapped
to them in one place (``src/python/error.rs``). Each message names the argument and
what is allowed; the attributes carry the same facts for programs.

- ``SmpcError(ValueError)``: a value smpc_rs rejects. ``except SmpcError`` catches
  every rejected value; being a ``ValueError`` keeps ``except ValueError`` working.

  - ``ParameterError``: an argument out of its range or domain: a number out of
    range, a non-finite entry, an array of the wrong length, a name a plant does not
    have or cannot have (``.name``, ``.allowed``, ``.value``; an integer argument's
    ``.value`` is the ``int`` given, exactly).
  - ``ExpressionError``: an equation of ``models.Expression`` that does not parse
    or names something unknown (``.name``, ``.expression``, ``.position``,
    ``.problem``).
  - ``MismatchError``: objects that must agree do not: the model's shape and the
    plant's, the controller's ``lam`` and the plant's relative degree, a
    disturbance channel and the plant's states, chunks of a study that do not follow
    each other.
  - ``UnknownKeyError``: a lookup in a result's table by a key it does not hold
    (``mc.metrics["rms"]``, ``mc.params``, ``mc.trajectories``); the message lists the
    keys there are. Also a ``KeyError``, so that code written for plain dicts keeps
    working.
  - ``ConcurrentUseError``: a law (``BoundLaw``, ``BatchLaw``) stepped, reset or
    restored from a second thread while a step of it is in progress (a law is stepped
    by one thread at a time; reading its ``k``, ``state``, ``last`` and ``estimate`` is
    safe from any thread, during a step too). Also a ``RuntimeError``, as Python
    raises for a resource used in a way that needs a lock.

- ``ArgumentTypeError(TypeError)``: an argument of the wrong type (``.name``,
  ``.allowed``, ``.value``). It is deliberately not an ``SmpcError``: a wrong type is
  a programming error, and ``except ValueError`` (hence ``except SmpcError``) around
  a study should not hide it. Catch ``(SmpcError, ArgumentTypeError)`` for both.
- ``InternalError(RuntimeError)``: a failure inside smpc_rs (a worker that died, a
  broken invariant). It is a bug to report, never the caller's fault, so it is
  neither an ``SmpcError`` nor a ``ValueError``.

Outside the hierarchy: results too large to allocate are a ``MemoryError``, the
operating system refusing a study's worker threads a plain ``RuntimeError`` (as
``threading`` raises), and an exception raised by a ``PythonPlant`` callable reaches
the caller as it is.

Every class takes the message first and pickles with its attributes (studies on
Dask or process pools send exceptions back by pickle).
"""

from __future__ import annotations

from typing import Any, Optional

__all__ = [
    "SmpcError",
    "ParameterError",
    "ExpressionError",
    "MismatchError",
    "UnknownKeyError",
    "ConcurrentUseError",
    "ArgumentTypeError",
    "InternalError",
    "SmpcWarning",
]


class SmpcError(ValueError):
    """Base class of every value smpc_rs rejects (a ``ValueError``)."""


class _Rejected(Exception):
    """The rejected argument's ``name``, what is ``allowed`` and the ``value`` given (``None`` where unknown)."""

    def __init__(
        self, message: str, name: Optional[str] = None, allowed: Optional[str] = None, value: Any = None
    ) -> None:
        super().__init__(message)
        self.name = name
        """The argument, e.g. ``"gamma"``, ``"x0"``, ``"Gaussian.std"``, ``'uncertainty["K"]'``."""
        self.allowed = allowed
        """What is allowed, in words, e.g. ``"in the open interval (-1, 1)"``."""
        self.value = value
        """What was given: the number; for a wrong length the length; for a non-finite entry that entry."""


class ParameterError(_Rejected, SmpcError):
    """An argument out of its allowed range or domain (a ``ValueError``)."""


class ExpressionError(SmpcError):
    """An equation of ``models.Expression`` that does not parse or names something unknown.

    ``expression`` is the equation whole and ``position`` a character index into it, so
    ``expression[position:]`` starts at the problem (as a parser's error carries the
    source and an offset into it); the message shows an equation longer than 80
    characters as the 30 characters either side of the position.
    """

    def __init__(
        self,
        message: str,
        name: Optional[str] = None,
        expression: Optional[str] = None,
        position: Optional[int] = None,
        problem: Optional[str] = None,
    ) -> None:
        super().__init__(message)
        self.name = name
        """Which equation: ``"f"``, ``"g"``, ``"p[i]"`` or ``"dgain"``."""
        self.expression = expression
        """Its text, whole (the message shows one longer than 80 characters as the part
        around ``position``), so that ``expression[position:]`` starts at the problem."""
        self.position = position
        """Character offset of the problem in ``expression`` (0-based, a ``str`` index)."""
        self.problem = problem
        """What is wrong there, e.g. ``'unknown name "x3"'``."""


class MismatchError(SmpcError):
    """Objects that must agree in shape do not (plant and model, plant and controller, channel and plant)."""


class UnknownKeyError(_Rejected, SmpcError, KeyError):
    """A key a result's table does not hold (a ``KeyError`` and an ``SmpcError``): ``.name``
    the table (``"metrics"``), ``.allowed`` the keys it holds, ``.value`` the key asked. Its
    message is printed as written (a plain ``KeyError`` shows the repr of its argument)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ConcurrentUseError(SmpcError, RuntimeError):
    """A law called from a second thread while one steps it (an ``SmpcError`` and a
    ``RuntimeError``): a law is stepped by one thread at a time. Give each thread its own
    law (``controller.bind(model)``) or hold a lock around its calls; reading ``k``,
    ``state``, ``last`` and ``estimate`` is safe from any thread."""


class ArgumentTypeError(_Rejected, TypeError):
    """An argument of the wrong type (a ``TypeError``, not an ``SmpcError``)."""


class InternalError(RuntimeError):
    """A failure inside smpc_rs: a bug in smpc_rs, to be reported (a ``RuntimeError``)."""


class SmpcWarning(UserWarning):
    """Base class of smpc_rs's warnings: something accepted that is likely not what was meant."""
