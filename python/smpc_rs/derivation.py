"""The paper's normal form (1) derived from a state-space model, with SymPy.

``docs/theory.md``, section 12: for a continuous model ``dx/dt = F(x, u, d)`` the output's
Lie derivatives ``y^(j)`` give the relative degree ``r`` (the first ``y^(j)`` that reads
``u``) and, by the forward differences that turn the paper's (25) into (26), the
coordinates ``xi_i = sum_j C(i-1, j) ts^j y^(j)`` and the prediction
``f + g u = sum_{j<r} C(r, j) ts^j y^(j) + ts^r y^(r)``; for a discrete model
``x(k+1) = F(x, u, d)`` the coordinates are the predicted outputs and ``f``, ``g`` are
exact. Expressions are the package's expression language (strings); this module parses
them into SymPy, differentiates, and prints the results back.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from math import comb
from typing import Any

import numpy as np

from ._tape import Tape
from .exceptions import ParameterError, SmpcError

__all__ = ["Derived", "derive", "names_at", "names_in", "parse", "rename", "source"]

_NUMBER = r"(?:\d[\d.]*|\.\d[\d.]*)(?:[eE][+-]?\d+)?"
_TOKEN = re.compile(rf"(?P<space>\s+)|(?P<num>{_NUMBER})|(?P<name>[^\W\d]\w*)|(?P<other>.)")

FUNCTIONS = "sin cos tan asin acos atan sinh cosh tanh exp log sqrt abs sign atan2 min max pow".split()
"""The expression language's functions."""
CONSTANTS = ("pi", "e")
"""The expression language's named constants."""


def _tokens(text: str) -> list[tuple[str, str, bool]]:
    """``(kind, text, is_call)`` for each token of ``text`` (a checked expression): a name
    is a call when the next token that is not white space is ``(``."""
    found = [(m.lastgroup or "other", m.group()) for m in _TOKEN.finditer(text)]
    out: list[tuple[str, str, bool]] = []
    following = ""  # the next token that is not white space, walking backwards
    for kind, tok in reversed(found):
        out.append((kind, tok, kind == "name" and following == "("))
        if kind != "space":
            following = tok
    out.reverse()
    return out


def names_at(text: str) -> list[tuple[str, int]]:
    """``(name, position)`` of each name an expression reads (not the functions it calls
    nor ``pi``, ``e``), in order."""
    out, at = [], 0
    for kind, tok, call in _tokens(text):
        if kind == "name" and not call and tok not in CONSTANTS:
            out.append((tok, at))
        at += len(tok)
    return out


def names_in(text: str) -> list[str]:
    """The names an expression reads, each once, in order of appearance."""
    return list(dict.fromkeys(name for name, _ in names_at(text)))


def rename(text: str, names: Mapping[str, str]) -> str:
    """``text`` with each name read (not a function called) replaced as ``names`` says."""
    return "".join(names.get(tok, tok) if kind == "name" and not call else tok for kind, tok, call in _tokens(text))


def _sympy() -> Any:
    try:
        import sympy
    except ImportError as err:  # pragma: no cover - sympy is a dependency
        raise ImportError("StateSpace derives the normal form with SymPy: pip install sympy") from err
    return sympy


def parse(text: str, values: Mapping[str, Any]) -> Any:
    """The SymPy expression of ``text`` (a checked expression), each name read replaced by
    ``values[name]`` (a symbol, or an expression such as a ``let`` value)."""
    sp = _sympy()
    from sympy.parsing.sympy_parser import parse_expr

    local: dict[str, Any] = {
        "abs": sp.Abs,
        "min": sp.Min,
        "max": sp.Max,
        "pow": sp.Pow,
        "sign": sp.sign,
        "atan2": sp.atan2,
    }
    local.update({f: getattr(sp, f) for f in FUNCTIONS if f not in local})
    placeholders: dict[str, str] = {}
    parts = []
    for kind, tok, call in _tokens(text):
        if kind == "name" and call:
            parts.append(f"_f_{tok}")
            local[f"_f_{tok}"] = local[tok]
        elif kind == "name":
            key = placeholders.setdefault(tok, f"_v{len(placeholders)}")
            local[key] = {"pi": sp.pi, "e": sp.E}.get(tok) if tok in CONSTANTS else values[tok]
            parts.append(key)
        elif tok == "^":
            parts.append("**")
        else:
            parts.append(tok)
    local = {k: v for k, v in local.items() if k.startswith("_")}
    return parse_expr("".join(parts), local_dict=local)


class _Printer:
    """SymPy expressions back into the expression language."""

    def __init__(self) -> None:
        sp = _sympy()
        from sympy.printing.str import StrPrinter

        class Printer(StrPrinter):
            def _print_Float(self, expr: Any) -> str:
                return repr(float(expr))

            def _print_Abs(self, expr: Any) -> str:
                return f"abs({self._print(expr.args[0])})"

            def _print_Exp1(self, expr: Any) -> str:
                return "e"

            def _minmax(self, name: str, args: Sequence[Any]) -> str:
                out = self._print(args[0])
                for a in args[1:]:
                    out = f"{name}({out}, {self._print(a)})"
                return out

            def _print_Min(self, expr: Any) -> str:
                return self._minmax("min", expr.args)

            def _print_Max(self, expr: Any) -> str:
                return self._minmax("max", expr.args)

        self.sp = sp
        self.printer = Printer()

    def __call__(self, expr: Any, names: Mapping[Any, Any], what: str) -> str:
        sp = self.sp
        # Derivatives of sign, abs, min and max, almost everywhere (docs/theory.md 12.1).
        expr = expr.replace(sp.DiracDelta, lambda *a: sp.Integer(0))
        expr = expr.replace(sp.Heaviside, lambda z, *a: (1 + sp.sign(z)) / 2)
        expr = expr.xreplace(dict(names))
        allowed = {"sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "sign", "atan2"}
        allowed |= {"Abs", "Min", "Max"}
        for call in expr.atoms(sp.Function):
            if type(call).__name__ not in allowed:
                raise SmpcError(
                    f"{what} contains {type(call).__name__}(...), which the expression language "
                    "cannot write; rewrite the equations without it"
                )
        for number in expr.atoms(sp.Number):
            if not bool(sp.Abs(number) < sp.oo) or number is sp.nan:
                raise SmpcError(f"{what} is not finite ({expr}): the equations divide by zero somewhere")
            if isinstance(number, sp.Float) and not math.isfinite(float(number)):
                # SymPy's floats have no range: ts^2 at ts = 1e300 is 1e600, which no double holds.
                raise ParameterError(
                    f"{what} has a coefficient beyond the double range ({sp.Float(number, 4)}): the "
                    "sampling period ts or a parameter is too large for the derived normal form",
                    "ts",
                    "a ts and parameters whose derived coefficients are doubles",
                    float(number),
                )
        return self.printer.doprint(expr).replace("**", "^")


def source(expr: Any, names: Mapping[Any, Any], what: str) -> str:
    """``expr`` written in the expression language, symbols replaced by ``names``
    (symbols named as the language should read them)."""
    return _Printer()(expr, names, what)


@dataclass(frozen=True)
class Derived:
    """The normal form of a state-space model (``docs/theory.md``, section 12), in SymPy.

    ``xi``, ``f``, ``g`` and ``dgain`` read the state and the parameters only (``u = 0`` in
    ``f``, ``d = 0`` everywhere: the law's model does not know the disturbance), and for a
    model not affine in ``u`` the input ``point`` they are linearised at.
    """

    r: int
    xi: tuple[Any, ...]
    f: Any
    g: Any
    dgain: Any
    matched: bool
    """Whether ``d`` first reaches the output where ``u`` does (then ``dgain`` is its gain)."""
    point: Any = None
    """For a model not affine in ``u``: the symbol of the input ``f`` and ``g`` are
    linearised at (docs/theory.md 12.6; they read it); ``None`` for an affine one."""


class _Probe:
    """Decides whether an expression vanishes identically: zero symbolically, or zero
    (relative to the size of its terms) at random points of the state, input and
    disturbance (standard normal) and of the parameters (within 10 % of their nominal
    values; uniform in (-1, 1) for a nominal 0)."""

    def __init__(self, symbols: Sequence[Any], nominal: Sequence[float], seed: int = 12345) -> None:
        rng = np.random.default_rng(seed)
        base = np.asarray(list(nominal), dtype=float)
        self.symbols = list(symbols)
        self.points = []
        for _ in range(12):
            near = base * (1.0 + 0.1 * rng.uniform(-1.0, 1.0, base.size))
            near = np.where(base == 0.0, rng.uniform(-1.0, 1.0, base.size), near)
            self.points.append(np.where(np.isnan(base), rng.normal(0.0, 1.0, base.size), near))

    def vanishes(self, expr: Any, tape: Tape) -> bool:
        sp = _sympy()
        if expr == 0:
            return True
        terms = sp.Add.make_args(expr)
        values = tape.function([expr, *terms], self.symbols)
        seen = False
        with np.errstate(all="ignore"):
            for point in self.points:
                try:
                    value, *parts = values(point)
                    v = abs(complex(value))
                    scale = sum(abs(complex(t)) for t in parts)
                except (ZeroDivisionError, OverflowError, ValueError, TypeError):
                    continue
                if np.isfinite(v) and np.isfinite(scale):
                    seen = True
                    if v > 1e-12 * scale:
                        return False
        return seen or bool(sp.simplify(expr) == 0)


def derive(
    dynamics: Sequence[Any],
    output: Any,
    states: Sequence[Any],
    u: Any,
    d: Any,
    params: Mapping[Any, float],
    ts: Any,
    discrete: bool,
    tape: Tape,
) -> Derived:
    """The normal form of ``dx/dt = F`` (or ``x(k+1) = F`` if ``discrete``) with output
    ``y = output``: SymPy expressions over the symbols ``states``, ``u``, ``d``, the
    parameters (``params``: symbol -> nominal value, where the probe samples them),
    ``ts`` (the sampling period's symbol) and the entries of ``tape`` (named values,
    docs/theory.md 12.5; the derivation adds its own)."""
    sp = _sympy()
    n = len(states)
    symbols = [*states, u, d, *params]
    nominal = [np.nan] * (n + 2) + [float(v) for v in params.values()]
    probe = _Probe(symbols, nominal)

    def reads(expr: Any, sym: Any) -> bool:
        return not probe.vanishes(tape.diff(expr, sym), tape)

    if reads(output, u) or reads(output, d):
        raise SmpcError("output must be a function of the states (and parameters): it reads u or d")
    # y^(j) (continuous) or y(k+j) (discrete), j = 0 .. r.
    ys = [output]
    # SymPy zeros, not Python's: xreplace returns a replacement as it is, so an equation that
    # is exactly ``u`` (``update=("u",)``) would become the int 0, which has no xreplace.
    zero = sp.Integer(0)
    nothing = {u: zero, d: zero}
    names = [str(x) for x in states]

    def at_rest(expr: Any) -> Any:  # u = d = 0
        return tape.subst(expr, nothing, "0")

    if discrete:
        free = [at_rest(sp.sympify(fi)) for fi in dynamics]
        # x(k+j) from x(k), u(k), d(k): inputs after u(k) do not reach y(k+j), j <= r.
        moved = [[tape.name(sp.sympify(fi), f"{x}_k1") for fi, x in zip(dynamics, names)]]

        def step(j: int) -> Any:
            while len(moved) < j:
                at = dict(zip(states, moved[-1]))
                key = f"k{len(moved) + 1}"
                moved.append([tape.name(tape.subst(fi, at, key), f"{x}_{key}") for fi, x in zip(free, names)])
            return tape.subst(output, dict(zip(states, moved[j - 1])), f"y{j}")

    else:

        def step(j: int) -> Any:
            prev = ys[j - 1]
            return tape.name(sum(tape.diff(prev, x) * fi for x, fi in zip(states, dynamics)), f"y{j}")

    r = 0
    for j in range(1, n + 1):
        ys.append(step(j))
        if reads(ys[j], u):
            r = j
            break
    if r == 0:
        kind = "y(k+j)" if discrete else "the output's derivatives"
        raise SmpcError(
            f"the input never reaches the output: none of {kind} for j = 1 .. {n} (the number of "
            "states) depends on u, so the plant has no relative degree and no normal form"
        )
    top = ys[r]
    slope = tape.diff(top, u)
    # Not affine in u: f and g of the prediction linearised at an input `point` (12.6).
    point = None if not reads(slope, u) else sp.Dummy("v", real=True)
    quiet = {d: zero}
    matched = not any(reads(y, d) for y in ys[:r])
    if point is None:
        # The gain of u at d = 0; at u = 0 too if a named value still reads u (it cannot
        # change the value of a slope that does not depend on u): the law's model has no u.
        slope = tape.subst(slope, quiet, "d0")
        if u in tape.depends(slope):
            slope = at_rest(slope)
        rest = at_rest(top)
    else:
        # A d whose gain moves with u is not matched (the law's model has one gain).
        matched = matched and not reads(tape.diff(top, d), u)
        linearised = {u: point, d: zero}
        slope = tape.subst(slope, linearised, "v")
        rest = tape.subst(top, linearised, "v") - slope * point
    gain = tape.subst(tape.diff(top, d), {u: zero}, "u0")
    matched = matched and not any(reads(gain, s) for s in (*states, u, d))
    if discrete:
        xi = tuple(at_rest(ys[i]) for i in range(r))
        f = rest
        g = slope
    else:
        zs = [tape.subst(y, quiet, "d0") for y in ys[:r]]
        xi = tuple(sum(comb(i, j) * ts**j * zs[j] for j in range(i + 1)) for i in range(r))
        f = sum(comb(r, j) * ts**j * zs[j] for j in range(r)) + ts**r * rest
        g = ts**r * slope
        gain = ts**r * gain
    # A matched gain reads parameters only: written out, for the core computes it once a run.
    dgain = tape.expand(gain) if matched else sp.Integer(0)
    return Derived(r=r, xi=xi, f=f, g=g, dgain=dgain, matched=matched, point=point)
