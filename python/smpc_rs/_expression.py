"""``Expression``: a plant in normal form (1) from expression strings, parsed and checked
once and run in Rust (public as ``smpc_rs.models.Expression``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Optional

from . import _args, _core, derivation
from ._keywords import keywords_checked
from ._plant import Plant, _named

__all__ = ["Expression"]


class Expression(Plant):
    """A user-defined plant in normal form (1), from expression strings, run in Rust.

    The equations are written over ``x1..xr``, ``eta1..eta_m`` and the names in ``params``,
    with ``+ - * / ^``, unary minus, parentheses, numbers (``1e-3``), ``pi``, ``e`` and the
    functions ``sin cos tan asin acos atan atan2 sinh cosh tanh exp log sqrt abs min max sign
    pow``. They are parsed and checked once, here, and evaluated in Rust over batches of runs
    (parameter-only sub-expressions once per batch). Parameters work with ``with_params`` and
    ``uncertainty`` like a built-in plant's; a run whose drawn parameters give a non-finite
    ``dgain`` stops at ``k = 0`` ("invalid plant parameters drawn").

    Parameters
    ----------
    r : int
        Relative degree (the length of ``x``).
    eta_dim : int
        Dimension of the internal state ``eta``.
    f, g : str
        The ``x_r`` equation: ``x_r(k+1) = f + g (u + d)`` (for the disturbance, with
        ``dgain``).
    p : sequence of str, default ()
        ``eta(k+1)``, one expression per internal state.
    dgain : str, default "1"
        The disturbance's gain into ``x_r(k+1)``, of the parameters only; it must be finite at
        ``params``.
    params : mapping of str to float, default {}
        Named parameters.
    let : mapping of str to str, optional
        Ordered intermediate names, each an expression of the states, the parameters and the
        names before it, usable in ``f``, ``g`` and ``p`` (``let={"dx": "x2 - x1"}``; each name
        is evaluated once per evaluation, in order, at most 128).

    Raises
    ------
    ExpressionError
        If an equation does not parse, names an unknown symbol, or holds a number too large
        for a double (``1e999``): the message names the expression, the position and the
        problem.
    ParameterError
        If ``dgain`` is not finite at ``params`` (``"1/a"`` with ``a = 0``), a count is wrong,
        or a parameter is not finite.

    Examples
    --------
    The ship of eq. (26), written out; it runs the same loop as ``ShipCourse``, bit for bit:

    >>> import numpy as np
    >>> import smpc_rs as sr
    >>> ship = sr.models.Expression(
    ...     2,
    ...     0,
    ...     f="(ts/T - 1)*x1 + (2 - ts/T)*x2 - alpha/(T*ts)*(x2 - x1)^3",
    ...     g="ts^2*K/T",
    ...     dgain="-ts^2*K/T",
    ...     params={"ts": 0.1, "T": 114.64, "K": 0.063, "alpha": 30.0},
    ... )
    >>> ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
    >>> a = sr.simulate(ship, ctrl, 300, reference=0.1)
    >>> b = sr.simulate(sr.models.ShipCourse(ts=0.1), ctrl, 300, reference=0.1)
    >>> bool(np.array_equal(a.y, b.y))
    True
    """

    _kind = "Expression"

    @keywords_checked
    def __init__(
        self,
        r: int,
        eta_dim: int,
        f: str,
        g: str,
        p: Sequence[str] = (),
        dgain: str = "1",
        params: Mapping[str, float] = {},
        let: Optional[Mapping[str, str]] = None,
    ) -> None:
        r = _args.size("Expression.r", r, min=0)
        eta_dim = _args.size("Expression.eta_dim", eta_dim, min=0)
        written: dict[str, Any] = dict(
            f=_args.string("Expression.f", f),
            g=_args.string("Expression.g", g),
            p=_args.strings("Expression.p", p, "a sequence of strings, one per internal state"),
            dgain=_args.string("Expression.dgain", dgain),
        )
        values = _named("Expression", params)  # the names read here, the values by the core
        as_written = (
            {}
            if let is None
            else _args.named("Expression.let", let, "a dict (or pairs) of name (str) -> expression (str)")
        )
        lets = _lets(r, eta_dim, values, as_written)
        self._let = tuple(as_written.items())
        if lets:  # the user's text checked as written, so that errors point into it
            names = [*(f"x{i + 1}" for i in range(r)), *(f"eta{i + 1}" for i in range(eta_dim)), *values, *lets]
            for what, src in [
                ("f", written["f"]),
                ("g", written["g"]),
                *((f"p[{i}]", e) for i, e in enumerate(written["p"])),
            ]:
                _core.check_expression(what, src, names)
        # The core reads the names as slots after eta, each computed once (docs/theory.md 12.5).
        slot = {name: f"eta{eta_dim + 1 + j}" for j, name in enumerate(lets)}
        self._core = _core.Plant.expression(
            r,
            eta_dim,
            derivation.rename(written["f"], slot),
            derivation.rename(written["g"], slot),
            [derivation.rename(src, slot) for src in written["p"]],
            written["dgain"],
            list(values.items()),
            [derivation.rename(src, slot) for src in lets.values()],
        )
        self._written = written

    def _identity(self) -> tuple:
        return (*super()._identity(), self._let)

    def _init_args(self) -> dict:
        w = self._written
        args = dict(r=self.r, eta_dim=self.eta_dim, f=w["f"], g=w["g"], p=list(w["p"]), dgain=w["dgain"])
        args["params"] = self.params
        if self._let:
            args["let"] = dict(self._let)
        return args

    def __repr__(self) -> str:
        w = self._written
        lets = f", let={dict(self._let)!r}" if self._let else ""
        return (
            f"Expression(r={self.r}, eta_dim={self.eta_dim}, f={w['f']!r}, g={w['g']!r}, p={list(w['p'])!r}, "
            f"dgain={w['dgain']!r}, params={self.params!r}{lets})"
        )


def _lets(r: int, eta_dim: int, params: Mapping[str, Any], pairs: Mapping[str, Any]) -> dict[str, str]:
    """``let`` names -> their expressions as written, each checked (a new identifier,
    reading only the states, the parameters and the names before it)."""
    states = [f"x{i + 1}" for i in range(r)] + [f"eta{i + 1}" for i in range(eta_dim)]
    out: dict[str, str] = {}
    for name, src in pairs.items():
        owner = f"Expression.let[{name!r}]"
        if name in (*states, *params, *derivation.CONSTANTS, *derivation.FUNCTIONS) or not name.isidentifier():
            raise _args.out_of_range(owner, "a new identifier (not a state, parameter, pi, e or function name)", name)
        _args.string(owner, src)
        _core.check_expression(f"let[{name!r}]", src, [*states, *params, *out])
        out[name] = src
    return out
