"""``StateSpace``: a plant as its user writes it, ``dx/dt = F(x, u, d)`` or
``x(k+1) = F(x, u, d)`` with an output ``y = h(x)``, and the paper's normal form (1)
derived from it (``docs/theory.md``, section 12; the derivation is ``smpc_rs.derivation``).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _args, _core, derivation
from ._expression import Expression
from ._keywords import keywords_checked
from ._plant import Plant, _params
from ._tape import Tape
from .exceptions import ExpressionError, MismatchError, ParameterError, SmpcError

__all__ = ["NormalForm", "StateSpace", "engine_state"]

_IDENTIFIER = re.compile(r"[^\W\d]\w*")
_RESERVED = ("u", "d", *derivation.CONSTANTS, *derivation.FUNCTIONS)
METHODS = ("rk4", "euler")
"""The integration methods of a continuous ``StateSpace``."""
DEFAULT_SUBSTEPS = {"rk4": 4, "euler": 1}
"""Integration steps per sample unless ``substeps`` is given."""
MAX_SUBSTEPS = 10_000
"""The most integration steps per sample: a sample is one step of the engine, which answers
Ctrl-C between steps (10^7 substeps made a sample take a minute)."""
TS_SYMBOL = "_ts_"
"""The sampling period's symbol in the derivation (shown as ``ts``)."""


def _name(owner: str, name: Any, taken: Sequence[str]) -> str:
    """A name the equations may use: an identifier, not reserved, not taken."""
    if not isinstance(name, str):
        raise _args.wrong_type(owner, "a name (str)", name)
    if not _IDENTIFIER.fullmatch(name):
        raise ParameterError(
            f"{owner} must be an identifier (a letter or _ then letters, digits, _), got {name!r}",
            owner,
            "an identifier",
            name,
        )
    if name in _RESERVED:
        raise ParameterError(
            f"{owner} may not be {name!r}: u is the input, d the disturbance, and "
            f"{', '.join(_RESERVED[2:])} belong to the expression language",
            owner,
            "a name other than u, d, pi, e and the function names",
            name,
        )
    if name in taken:
        raise ParameterError(f"{owner}: the name {name!r} is used twice", owner, "distinct names", name)
    return name


def _check(what: str, source: str, readable: Sequence[str], known: Mapping[str, Sequence[str]]) -> None:
    """Checks one of the user's equations as written: its syntax (the core's parser) and
    that it reads only the names it may, so that errors show the user's text and position."""
    _core.check_expression(
        what, source, [*dict.fromkeys([*readable, "u", "d", *(n for ns in known.values() for n in ns)])]
    )
    for name, at in derivation.names_at(source):
        if name not in readable:
            shown = "; ".join(f"{kind} {', '.join(ns)}" for kind, ns in known.items() if ns)
            why = "u and d are not" if name in ("u", "d") else f"{name!r} is not"
            problem = f'unknown name "{name}" here'
            raise ExpressionError(
                f"{what} = {source!r}: at position {at}: {problem} ({why} readable here; "
                f"the model's names: {shown}; rhs/update and let also read u and d; a let entry "
                "only the entries before it)",
                what,
                source,
                at,
                problem,
            )


def _equation(owner: str, value: Any) -> str:
    """One equation as the expression language's text: a string as it is, a SymPy
    expression printed (its symbols read by their names)."""
    if isinstance(value, str):
        return value
    sympy = sys.modules.get("sympy")  # a SymPy expression means SymPy is imported
    if sympy is not None and isinstance(value, sympy.Basic):
        return derivation.source(sympy.sympify(value), {}, owner)
    raise _args.wrong_type(owner, "an expression (a str, or a SymPy expression)", value)


def _equations(owner: str, value: Any, count_name: str) -> list[str]:
    """A sequence of equations (strings or SymPy expressions; a single one is not one)."""
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise _args.wrong_type(owner, f"a sequence of expressions (str or SymPy), {count_name}", value)
    return [_equation(f"{owner}[{i}]", v) for i, v in enumerate(value)]


def _pairs(owner: str, value: Any) -> list[tuple[str, Any]]:
    """An ordered mapping (a dict, or a sequence of ``(name, value)`` pairs) as pairs."""
    if value is None:
        return []
    return list(_args.named(owner, value, "a dict (or pairs) of name (str) -> expression (str)").items())


@dataclass(frozen=True)
class NormalForm:
    """The normal form (1) derived from a ``StateSpace`` (``docs/theory.md``, section 12),
    in the plant's own names: what the law uses.

    ``xi`` are the coordinates ``xi_1(x) .. xi_r(x)``, ``f`` and ``g`` the ``x_r`` equation
    ``x_r(k+1) = f(x) + g(x) u(k) + dgain d(k)`` (``dgain`` 0 when ``d`` is unmatched);
    they may read the named values of ``let``.
    """

    r: int
    states: tuple[str, ...]
    xi: tuple[str, ...]
    f: str
    g: str
    dgain: str
    matched: bool
    """Whether ``d`` enters where ``u`` does (``d`` first reaches the output with ``u``)."""
    ts: float = 0.0
    """The sampling period the expressions' ``ts`` stands for."""
    let: tuple[tuple[str, str], ...] = ()
    """The named values ``xi``, ``f`` and ``g`` read, in order (``(name, expression)``):
    values that would be large written out in full (docs/theory.md 12.5); usually none."""
    linearised_at: str = ""
    """For a model not affine in ``u``: the name of the input ``f`` and ``g`` are
    linearised at (they read it; the laws evaluate them at their own inputs, docs/theory.md 12.6);
    empty for an affine model."""
    _plant: Any = None

    def __str__(self) -> str:
        rows = [f"relative degree r = {self.r}, state ({', '.join(self.states)}), ts = {self.ts!r}"]
        rows += [f"{name} = {value}" for name, value in self.let]
        rows += [f"xi{i + 1} = {c}" for i, c in enumerate(self.xi)]
        rows += [f"f = {self.f}", f"g = {self.g}"]
        rows.append(f"dgain = {self.dgain}" if self.matched else "d is unmatched (dgain = 0)")
        if self.linearised_at:
            rows.append(
                f"not affine in u: f and g are linearised at the input {self.linearised_at} "
                "(the laws evaluate them at their own inputs)"
            )
        return "\n".join(rows)

    def expression(self) -> Any:
        """The normal form as an ``Expression`` plant in ``x1 .. xr``, for a plant without
        internal dynamics (``r`` = the number of states) whose coordinates SymPy can
        invert: ``f`` and ``g`` rewritten in ``xi``, parameters as they are now."""
        return self._plant._expression()


class StateSpace(Plant):
    """A plant given by its state-space equations, with the paper's normal form derived.

    Write the model as you know it; the relative degree ``r`` and the normal form
    (``xi(x)``, ``f(x)``, ``g(x)``) are derived with SymPy (``normal_form()`` shows them): for a
    continuous model by the forward differences that turn the paper's (25) into (26), for a
    discrete one exactly (docs/theory.md, Section 12). The true plant runs in its own
    coordinates: ``x0`` of ``simulate`` and the studies is the state ``x``, results hold it
    (``res.state``), and the step API takes it (``ctrl.bind(plant).step(x)``).

    The expressions are the language of ``Expression``: ``+ - * / ^``, numbers, ``pi``,
    ``e`` and ``sin cos tan asin acos atan atan2 sinh cosh tanh exp log sqrt abs min max
    sign pow``, over the states, the input ``u``, the disturbance ``d`` (the ``disturbance=``
    signal ``d(k)``, held over a sample), the parameters and the ``let`` names. SymPy
    expressions are taken as well (their symbols read by name: ``sympy.Symbol("psi")`` is
    the state ``psi``); they are printed into the language, and ``repr`` shows the text.

    Parameters
    ----------
    states : sequence of str
        The state's names, at least one (``("psi", "r")``).
    output : str or SymPy expression
        ``y`` as an expression of the states.
    rhs : sequence of str or SymPy expressions, optional
        ``dx/dt``, one expression per state: a continuous model. Give ``rhs`` or ``update``.
    update : sequence of str or SymPy expressions, optional
        ``x(k+1)``, one expression per state: a discrete model.
    ts : float
        The sampling period ``> 0`` (the law's sample; for a discrete model the period its
        update is); the time unit of ``settling_time`` and ``iae``.
    params : mapping of str to float, optional
        Named parameters, uncertain in studies like a built-in plant's (``with_params``,
        ``uncertainty=``).
    let : mapping of str to str (or SymPy expressions), optional
        Ordered intermediate names, each an expression of the states, ``u``, ``d``, the
        parameters and the entries before it.
    method : {"rk4", "euler"}, default "rk4"
        How a continuous plant is integrated over each sample.
    substeps : int, optional
        Integration steps per sample, at most 10,000: default 4 for ``"rk4"``, 1 for ``"euler"`` (one Euler
        step is the discretisation of (26), so the ship's ODE then runs the same loop as
        ``ShipCourse``).

    Raises
    ------
    ParameterError
        If an argument is out of its range or missing (neither or both of ``rhs`` and
        ``update``, a repeated or reserved name, a wrong number of equations).
    ExpressionError
        If an equation does not parse or names an unknown symbol (with its position).
    SmpcError
        If the input never reaches the output (no relative degree, no normal form).

    Notes
    -----
    A plant whose equations never read ``d`` refuses a non-zero disturbance.
    ``analysis.zero_dynamics(plant, x_eq)`` gives the zero dynamics at an equilibrium;
    ``simulate`` warns (``ZeroDynamicsWarning``) when a run starts at one whose zero dynamics
    are unstable.

    Examples
    --------
    The paper's ship (25), ``T psi'' + psi' + alpha psi'^3 = K (delta - d)``, as written:

    >>> import smpc_rs as sr
    >>> ship = sr.models.StateSpace(
    ...     ("psi", "r"),
    ...     "psi",
    ...     rhs=("r", "(K*(u - d) - r - alpha*r^3)/T"),
    ...     ts=0.1,
    ...     params={"T": 114.64, "K": 0.063, "alpha": 30.0},
    ...     method="euler",
    ... )
    >>> ship.r, str(ship.normal_form().g)
    (2, 'K*ts^2/T')
    >>> ship.xi_from_state([0.1, 0.002])  # [psi, psi + ts r]
    [0.1, 0.10020000000000001]
    >>> res = sr.simulate(ship, sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5), 300, reference=0.1, x0=[0.0, 0.0])
    >>> res.state.shape, res.state_names
    ((300, 2), ('psi', 'r'))
    """

    _kind = "StateSpace"

    @keywords_checked
    def __init__(
        self,
        states: Sequence[str],
        output: str,
        *,
        rhs: Optional[Sequence[str]] = None,
        update: Optional[Sequence[str]] = None,
        ts: float,
        params: Optional[Mapping[str, float]] = None,
        let: Optional[Mapping[str, str]] = None,
        method: str = "rk4",
        substeps: Optional[int] = None,
    ) -> None:
        names: list[str] = []
        for i, s in enumerate(_args.strings("StateSpace.states", states, "a sequence of state names (str)")):
            names.append(_name(f"StateSpace.states[{i}]", s, names))
        if not names:
            raise ParameterError(
                "StateSpace.states must name at least one state", "StateSpace.states", "at least one name", 0
            )
        values = _params("StateSpace", params or {})
        for p in values:
            _name(f"StateSpace.params[{p!r}]", p, names)
        lets = _pairs("StateSpace.let", let)
        let_names: list[str] = []
        for name, _ in lets:
            _name(f"StateSpace.let[{name!r}]", name, [*names, *values, *let_names])
            let_names.append(name)
        lets = [(name, _equation(f"StateSpace.let[{name!r}]", src)) for name, src in lets]
        if (rhs is None) == (update is None):
            raise ParameterError(
                "StateSpace takes either rhs (dx/dt, continuous) or update (x(k+1), discrete), not "
                + ("both" if rhs is not None else "neither"),
                "rhs",
                "one of rhs and update",
                None,
            )
        discrete = update is not None
        which = "update" if discrete else "rhs"
        dynamics = _equations(f"StateSpace.{which}", update if discrete else rhs, "one per state")
        if len(dynamics) != len(names):
            raise ParameterError(
                f"StateSpace.{which} must have one expression per state ({len(names)}: {', '.join(names)}), "
                f"got {len(dynamics)}",
                f"StateSpace.{which}",
                f"{len(names)} expressions",
                len(dynamics),
            )
        output = _equation("StateSpace.output", output)
        ts = _args.real("StateSpace.ts", ts)
        if not (np.isfinite(ts) and ts > 0):
            raise _args.out_of_range("StateSpace.ts", "a finite number > 0 (s)", ts)
        method = _args.string("StateSpace.method", method)
        if method not in METHODS:
            raise ParameterError(
                f"StateSpace.method must be one of {', '.join(map(repr, METHODS))}, got {method!r}",
                "StateSpace.method",
                " or ".join(METHODS),
                method,
            )
        if discrete and method != "rk4" or discrete and substeps is not None:
            raise ParameterError(
                "StateSpace.method and substeps are for continuous models (rhs); a discrete update is its own step",
                "StateSpace.method",
                "not given with update",
                method,
            )
        steps = (
            DEFAULT_SUBSTEPS[method]
            if substeps is None
            else _args.integer("StateSpace.substeps", substeps, min=1, max=MAX_SUBSTEPS)
        )

        # The user's text checked as written, so that errors show it with positions.
        readable = [*names, "u", "d", *values]
        known = dict(states=names, params=list(values), lets=let_names)
        for j, (name, src) in enumerate(lets):
            later = [n for n in derivation.names_in(src) if n in let_names[j:]]
            if later:
                raise ParameterError(
                    f"StateSpace.let[{name!r}] reads {later[0]!r}, which is defined "
                    + ("by this entry itself" if later[0] == name else "after it")
                    + ": an entry may read only the entries before it (no cycles)",
                    f"StateSpace.let[{name!r}]",
                    "expressions of the states, u, d, the parameters and earlier let names",
                    src,
                )
            _check(f"let[{name!r}]", src, [*readable, *let_names[:j]], known)
        for i, src in enumerate(dynamics):
            _check(f"{which}[{i}]", src, [*readable, *let_names], known)
        _check("output", output, [*names, *values, *let_names], known)

        self._spec: dict[str, Any] = dict(
            states=tuple(names),
            output=output,
            rhs=None if discrete else tuple(dynamics),
            update=tuple(dynamics) if discrete else None,
            ts=ts,
            let=tuple(lets),
            method=method,
            substeps=substeps,
        )
        self._derived = _derive(names, output, dynamics, lets, values, ts, discrete)
        n = len(names)
        slot = {s: f"eta{i + 1}" for i, s in enumerate(names)}
        slot.update({"u": f"eta{n + 1}", "d": f"eta{n + 2}"})
        slot.update({name: f"eta{n + 3 + j}" for j, (name, _) in enumerate(lets)})
        slot.update({p: f"par{j + 1}" for j, p in enumerate(values)})
        symbols = self._derived.symbols
        # The derived model reads the state, the parameters and its named values (slots
        # after the state: docs/theory.md 12.5), never u or d.
        to_slots = {symbols[k]: _symbol(v) for k, v in slot.items() if k in symbols and k not in ("u", "d")}
        to_slots[self._derived.ts] = derivation._sympy().Float(ts)
        tape = self._derived.tape
        inner = self._derived.intermediates()
        d = self._derived.normal
        linearised = d.point is not None
        if linearised:  # the input f and g are linearised at: the slot after the state (12.6)
            to_slots[d.point] = _symbol(f"eta{n + 1}")
        to_slots.update({e: _symbol(f"eta{n + 1 + linearised + j}") for j, e in enumerate(inner)})
        uses_d = any("d" in derivation.names_in(src) for src in [*dynamics, *(s for _, s in lets)])
        self._core = _core.Plant.state_space(
            list(names),
            [derivation.rename(src, slot) for _, src in lets],
            [derivation.rename(src, slot) for src in dynamics],
            [derivation.source(tape.values[e], to_slots, tape.hints[e]) for e in inner],
            linearised,
            [derivation.source(c, to_slots, f"xi{i + 1}") for i, c in enumerate(d.xi)],
            derivation.source(d.f, to_slots, "f"),
            derivation.source(d.g, to_slots, "g"),
            derivation.source(d.dgain, to_slots, "dgain"),
            "discrete" if discrete else method,
            ts,
            steps,
            uses_d,
            list(values.items()),
        )

    @property
    def states(self) -> tuple[str, ...]:
        """The state names."""
        return self._spec["states"]

    @property
    def n(self) -> int:
        """The number of states."""
        return len(self._spec["states"])

    @property
    def discrete(self) -> bool:
        """Whether the model is a discrete update (else ``dx/dt``)."""
        return self._spec["update"] is not None

    @property
    def linearised(self) -> bool:
        """Whether ``y(k+r)`` (or ``y^(r)``) is not affine in ``u``: then the derived ``f``,
        ``g`` are its linearisation at an input, which the one-step laws iterate and the horizon
        law evaluates at each planned input (docs/theory.md 12.6)."""
        return self._derived.normal.point is not None

    @property
    def ts(self) -> float:
        """The sampling period (s)."""
        return self._spec["ts"]

    @property
    def eta_dim(self) -> int:
        """The engine's ``eta`` of a state-space plant is its state: ``n``."""
        return self._core.eta_dim

    def xi_from_state(self, x: Sequence[float]) -> list[float]:
        """The normal-form coordinates ``xi(x) = [xi_1 .. xi_r]`` the law sees at state ``x``."""
        return self._core.xi_from_state(self._state("x", x))

    def dynamics(self, x: Sequence[float], u: float = 0.0, d: float = 0.0) -> list[float]:
        """``F(x, u, d)``: ``dx/dt`` of a continuous model, ``x(k+1)`` of a discrete one."""
        return self._core.dynamics(self._state("x", x), _args.real("u", u), _args.real("d", d))

    def drift_gain(self, xi: Sequence[float], eta: Sequence[float] = (), at: float = 0.0) -> tuple[float, float]:
        """``(f, g)`` of the derived ``x_r`` equation at the state ``eta = x`` (``xi`` is
        ``xi_from_state(x)``; ``f`` and ``g`` read the state only); for a model not affine in
        ``u``, linearised at the input ``at`` (``x_r(k+1) = f + g u + O((u - at)^2)``,
        docs/theory.md 12.6)."""
        return self._core.drift_gain(xi, eta, at)

    def internal(self, xi: Sequence[float], eta: Sequence[float] = ()) -> list[float]:
        """Not defined: a state-space plant's state moves with ``u`` (see ``dynamics``)."""
        raise MismatchError(
            "a StateSpace plant has no u-free internal dynamics p(xi, eta): its state moves with u "
            "(see StateSpace.dynamics and zero_dynamics in smpc_rs.analysis)"
        )

    def _shown_names(self) -> dict[Any, Any]:
        """Symbols as the user reads them: their names, ``ts`` for the sampling period (its
        value where a name ``ts`` is the user's own), and the derived model's named values
        under names made from the user's (``dr_a16``: the derivative of ``a16`` by ``r``)."""
        d = self._derived
        names = {sym: _symbol(name) for name, sym in d.symbols.items()}
        names[d.ts] = derivation._sympy().Float(self.ts) if "ts" in d.symbols else _symbol("ts")
        taken = {*d.symbols, "ts"}
        if d.normal.point is not None:
            names[d.normal.point] = _symbol(_unique("u_lin", taken))
            taken.add(str(names[d.normal.point]))
        for entry in d.intermediates():
            name = _unique(d.tape.hints[entry], taken)
            taken.add(name)
            names[entry] = _symbol(name)
        return names

    def normal_form(self) -> NormalForm:
        """The derived normal form in the plant's own names (print it to read ``f`` and ``g``)."""
        d = self._derived
        names = self._shown_names()
        shown = lambda e, what: derivation.source(e, names, what)  # noqa: E731
        return NormalForm(
            r=d.normal.r,
            states=self.states,
            xi=tuple(shown(c, f"xi{i + 1}") for i, c in enumerate(d.normal.xi)),
            f=shown(d.normal.f, "f"),
            g=shown(d.normal.g, "g"),
            dgain=shown(d.normal.dgain, "dgain"),
            matched=d.normal.matched,
            ts=self.ts,
            let=tuple((str(names[e]), shown(d.tape.values[e], str(names[e]))) for e in d.intermediates()),
            linearised_at="" if d.normal.point is None else str(names[d.normal.point]),
            _plant=self,
        )

    def _expression(self) -> Any:
        sp = derivation._sympy()
        d = self._derived
        r = d.normal.r
        if d.normal.point is not None:
            raise MismatchError(
                "the model is not affine in u: its f and g are a linearisation at an input "
                "(docs/theory.md 12.6), not the f + g u of an Expression"
            )
        if r != self.n:
            raise MismatchError(
                f"the normal form has internal dynamics (r = {r} < {self.n} states): it is not an "
                "Expression in x1 .. xr alone; the law uses f(x), g(x) at the plant's state"
            )
        states = [d.symbols[s] for s in self.states]
        xs = sp.symbols(f"x1:{r + 1}", real=True)
        coordinates = [d.tape.expand(c) for c in d.normal.xi]
        solved = sp.solve([sp.Eq(c, x) for c, x in zip(coordinates, xs)], states, dict=True)
        if len(solved) != 1:
            raise SmpcError(
                f"SymPy finds {len(solved)} solutions of xi(x) = (x1 .. x{r}) for the state: the "
                "coordinates cannot be inverted into one Expression"
            )
        back = solved[0]
        names = self._shown_names()
        names[d.ts] = sp.Float(self.ts)
        names.update({x: _symbol(str(x)) for x in xs})

        def shown(e: Any, what: str) -> str:
            return derivation.source(sp.simplify(e.xreplace(back)), names, what)

        # The derived model's named values become the Expression's let names.
        lets = {str(names[e]): shown(d.tape.values[e], str(names[e])) for e in d.intermediates()}
        return Expression(
            r,
            0,
            f=shown(d.normal.f, "f"),
            g=shown(d.normal.g, "g"),
            dgain=shown(d.normal.dgain, "dgain"),
            params=self.params,
            let=lets or None,
        )

    def _state(self, name: str, x: Any) -> list[float]:
        arr = _args.vector(name, x)
        if arr.size != self.n:
            raise ParameterError(
                f"{name} must have one value per state ({self.n}: {', '.join(self.states)}), got {arr.size}",
                name,
                f"{self.n} values",
                arr.size,
            )
        return arr.tolist()

    def _identity(self) -> tuple:
        return (self._kind, tuple(sorted(self._spec.items(), key=lambda kv: kv[0])), tuple(self.params.items()))

    def _init_args(self) -> dict:
        spec = dict(self._spec)
        spec["let"] = list(spec["let"])
        spec["params"] = self.params
        if spec["update"] is not None:
            del spec["method"], spec["substeps"], spec["rhs"]
        else:
            del spec["update"]
        return spec

    def __repr__(self) -> str:
        s = self._spec
        eq = f"update={list(s['update'])!r}" if s["update"] is not None else f"rhs={list(s['rhs'])!r}"
        extra = "" if s["update"] is not None else f", method={s['method']!r}"
        lets = f", let={dict(s['let'])!r}" if s["let"] else ""
        return (
            f"StateSpace({list(s['states'])!r}, {s['output']!r}, {eq}, ts={s['ts']!r}, "
            f"params={self.params!r}{lets}{extra})"
        )


def _unique(name: str, taken: Any) -> str:
    """``name``, or ``name_2``, ``name_3``, ... : the first not in ``taken``."""
    out, k = name, 2
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    return out


def _symbol(name: str) -> Any:
    return derivation._sympy().Symbol(name, real=True)


@dataclass(frozen=True)
class _Derivation:
    symbols: dict[str, Any]
    """A SymPy symbol per name (states, ``u``, ``d``, parameters)."""
    ts: Any
    """The sampling period's symbol (the derived expressions read it)."""
    dynamics: tuple[Any, ...]
    """``F``, over the symbols and the entries of ``tape``."""
    output: Any
    normal: derivation.Derived
    tape: Tape
    """The named values the expressions read (``let`` names and derived ones that would
    be large written out: docs/theory.md 12.5)."""

    def intermediates(self) -> list[Any]:
        """The entries the derived model (coordinates, ``f``, ``g``, ``dgain``) reads, in order."""
        d = self.normal
        return self.tape.closure([*d.xi, d.f, d.g, d.dgain])


def _derive(
    states: Sequence[str],
    output: str,
    dynamics: Sequence[str],
    lets: Sequence[tuple[str, str]],
    params: Mapping[str, float],
    ts: float,
    discrete: bool,
) -> _Derivation:
    """The SymPy symbols of every name and the derived normal form."""
    symbols = {name: _symbol(name) for name in [*states, "u", "d", *params]}
    period = _symbol(TS_SYMBOL)
    tape = Tape()
    values: dict[str, Any] = dict(symbols)
    for name, src in lets:
        values[name] = tape.name(derivation.parse(src, values), name)
    F = tuple(derivation.parse(src, values) for src in dynamics)
    h = derivation.parse(output, values)
    normal = derivation.derive(
        F,
        h,
        [symbols[s] for s in states],
        symbols["u"],
        symbols["d"],
        {symbols[p]: v for p, v in params.items()},
        period,
        discrete,
        tape,
    )
    return _Derivation(symbols=symbols, ts=period, dynamics=F, output=h, normal=normal, tape=tape)


def engine_state(plant: Plant, x0: Any, eta0: Any) -> tuple[list[float], list[float]]:
    """``(xi(0), eta(0))`` for the engine from an entry point's ``x0`` and ``eta0``: a
    normal-form plant's as given (zeros by default); a ``StateSpace`` plant's ``x0`` is its
    state ``x(0)`` (zeros by default), the engine's ``eta(0)``, with ``xi(0) = xi(x(0))``."""
    if not isinstance(plant, StateSpace):
        xi = [0.0] * plant.r if x0 is None else _args.vector("x0", x0).tolist()
        eta = [0.0] * plant.eta_dim if eta0 is None else _args.vector("eta0", eta0).tolist()
        return xi, eta
    if eta0 is not None:
        raise ParameterError(
            "eta0 is for normal-form plants: a StateSpace plant's initial state is x0, its state "
            f"({', '.join(plant.states)})",
            "eta0",
            "None for a StateSpace plant",
            eta0,
        )
    x = [0.0] * plant.n if x0 is None else plant._state("x0", x0)
    bad = [i for i, v in enumerate(x) if not np.isfinite(v)]
    if bad:  # checked here: the engine sees x(0) as its eta(0) and would name eta0
        raise ParameterError(f"x0 must be finite, but entry {bad[0]} is {x[bad[0]]}", "x0", "finite values", x[bad[0]])
    return plant.xi_from_state(x), x
