"""The tables of a result (metrics by name, drawn parameters by name, recorded runs by
index): dicts whose missing key says what there is, not a bare ``KeyError: 'rms'``; and
how a sweep's grid value is written in a result's summary, a figure or the CLI's tables."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, Union

from ._args import did_you_mean
from .exceptions import UnknownKeyError


class Keyed(dict):
    """A ``dict`` whose missing key raises ``UnknownKeyError`` (a ``KeyError``):
    ``"no metric 'rms'; the metrics are rms_error, max_abs_error, ..."``. ``table`` names
    the table (the error's ``.name``), ``one`` and ``many`` what a key is; ``hint`` is added
    when the table is empty (how to fill it)."""

    def __init__(
        self,
        items: Union[Mapping[Any, Any], Iterable[tuple[Any, Any]]],
        table: str,
        one: str,
        many: str,
        hint: str = "",
    ) -> None:
        super().__init__(items)
        self.table, self.one, self.many, self.hint = table, one, many, hint

    def __missing__(self, key: Any) -> Any:
        keys = ", ".join(map(str, self))
        there = f"the {self.many} are {keys}" if keys else f"there are no {self.many}{self.hint}"
        message = f"no {self.one} {key!r}; {there}{did_you_mean(key, self)}"
        raise UnknownKeyError(message, self.table, keys or "none", key)


def format_grid_value(v: Any) -> str:
    """A grid value as written: ``0.05``, ``[-0.5]``, an uncertainty's repr."""
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else repr(v)
