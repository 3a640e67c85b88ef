"""Named intermediate values for the derivation of the normal form (``docs/theory.md``,
section 12.5): differentiation by the chain rule and substitution through an ordered list
of values, so that names built on each other do not grow exponentially when written out.

A value is only named (becomes an *entry*) when it would be large written out in full
(more than ``INLINE_LIMIT`` nodes); smaller ones are used in place, so a model whose
names stay small is derived exactly as by full substitution.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Optional

__all__ = ["INLINE_LIMIT", "Tape"]

INLINE_LIMIT = 400
"""The most nodes a value may have written out in full and still be used in place."""


def _sympy() -> Any:
    import sympy

    return sympy


class Tape:
    """An ordered list of named values ``m_k = v_k(z, m_1 .. m_(k-1))`` over base symbols ``z``.

    ``name`` makes an entry of a large value; ``diff`` and ``subst`` differentiate and
    substitute through the entries, each derived entry computed once; ``function`` (NumPy)
    and ``at`` (SymPy numbers) evaluate expressions with the entries they read, in order."""

    def __init__(self, limit: Optional[int] = None) -> None:
        self.limit = INLINE_LIMIT if limit is None else limit
        """Values of at most this many nodes written out are used in place (``INLINE_LIMIT``)."""
        self.values: dict[Any, Any] = {}
        """Entry symbol -> its value, in order (each reads only entries before it)."""
        self.hints: dict[Any, str] = {}
        """Entry symbol -> a readable name (``normal_form()`` shows it)."""
        self._size: dict[Any, int] = {}
        self._deps: dict[Any, frozenset] = {}
        self._index: dict[Any, int] = {}
        self._derived: dict[tuple, Any] = {}
        self._functions: dict[tuple, tuple[Any, list[Any]]] = {}

    # -- entries -------------------------------------------------------------------------

    def entries_in(self, expr: Any) -> list[Any]:
        """The entries ``expr`` reads directly, in order."""
        return sorted((s for s in expr.free_symbols if s in self._index), key=self._index.__getitem__)

    def size(self, expr: Any) -> int:
        """The number of nodes of ``expr`` written out in full (entries substituted)."""
        sp = _sympy()
        return sum(self._size.get(node, 1) for node in sp.preorder_traversal(expr))

    def depends(self, expr: Any) -> frozenset:
        """The base symbols ``expr`` reads, directly or through entries."""
        out: set[Any] = set()
        for s in expr.free_symbols:
            out |= self._deps[s] if s in self._index else {s}
        return frozenset(out)

    def name(self, value: Any, hint: str) -> Any:
        """``value`` itself if it is small written out, else a new entry standing for it."""
        size = self.size(value)
        if size <= self.limit:
            return value
        sp = _sympy()
        entry = sp.Dummy(f"m{len(self.values)}", real=True)
        self._index[entry] = len(self.values)
        self.values[entry] = value
        self.hints[entry] = hint
        self._size[entry] = size
        self._deps[entry] = self.depends(value)
        return entry

    def closure(self, exprs: Sequence[Any]) -> list[Any]:
        """The entries ``exprs`` read, with the entries those read, in order."""
        seen: set = set()
        todo = [e for expr in exprs for e in self.entries_in(expr)]
        while todo:
            e = todo.pop()
            if e not in seen:
                seen.add(e)
                todo.extend(self.entries_in(self.values[e]))
        return sorted(seen, key=self._index.__getitem__)

    # -- the derivation's operations ----------------------------------------------------------

    def diff(self, expr: Any, s: Any) -> Any:
        """The total derivative ``D_s expr`` by the chain rule through the entries."""
        sp = _sympy()
        out = sp.diff(expr, s)
        for entry in self.entries_in(expr):
            d = self._derivative(entry, s)
            if d != 0:
                out += sp.diff(expr, entry) * d
        return out

    def _derivative(self, entry: Any, s: Any) -> Any:
        key = ("d", entry, s)
        if key not in self._derived:
            if s in self._deps[entry]:
                value = self.diff(self.values[entry], s)
                self._derived[key] = self.name(value, f"d{s}_{self.hints[entry]}")
            else:
                self._derived[key] = _sympy().Integer(0)
        return self._derived[key]

    def subst(self, expr: Any, rule: Mapping[Any, Any], key: str) -> Any:
        """``expr`` with the base symbols replaced as ``rule`` says, through the entries
        (an entry that reads a replaced symbol becomes one of its own, once per ``key``:
        the same ``key`` must always mean the same ``rule``)."""
        full = dict(rule)
        for entry in self.entries_in(expr):
            if self._deps[entry] & rule.keys():
                memo = ("s", key, entry)
                if memo not in self._derived:
                    value = self.subst(self.values[entry], rule, key)
                    self._derived[memo] = self.name(value, f"{self.hints[entry]}_{key}")
                full[entry] = self._derived[memo]
        return expr.xreplace(full)

    def expand(self, expr: Any) -> Any:
        """``expr`` written out in full (every entry substituted): for small results only."""
        for entry in reversed(self.closure([expr])):
            expr = expr.xreplace({entry: self.values[entry]})
        return expr

    # -- numbers ------------------------------------------------------------------------

    def function(self, exprs: Sequence[Any], symbols: Sequence[Any]) -> Any:
        """A function of a point (the values of ``symbols``) that gives ``exprs`` there, by
        NumPy arithmetic, the entries they read evaluated in order."""
        sp = _sympy()
        entries = [(e, *self._function(e, symbols)) for e in self.closure(exprs)]
        outs = []
        for expr in exprs:
            args = [*symbols, *self.entries_in(expr)]
            outs.append((sp.lambdify(args, expr, modules="numpy"), args))

        def at(point: Sequence[Any]) -> list[Any]:
            known = dict(zip(symbols, point))
            for entry, f, args in entries:
                known[entry] = f(*(known[a] for a in args))
            return [f(*(known[a] for a in args)) for f, args in outs]

        return at

    def _function(self, entry: Any, symbols: Sequence[Any]) -> tuple[Any, list[Any]]:
        key = (entry, tuple(symbols))
        if key not in self._functions:
            sp = _sympy()
            value = self.values[entry]
            args = [*symbols, *self.entries_in(value)]
            self._functions[key] = (sp.lambdify(args, value, modules="numpy"), args)
        return self._functions[key]

    def at(self, point: Mapping[Any, Any], exprs: Sequence[Any]) -> dict[Any, Any]:
        """``point`` (base symbol -> SymPy number) with the values of the entries ``exprs``
        read, each by SymPy's own evaluation (``evalf``) in order."""
        out = dict(point)
        for entry in self.closure(exprs):
            out[entry] = self.values[entry].xreplace(out).evalf()
        return out
