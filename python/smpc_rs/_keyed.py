"""The tables of a result (metrics by name, drawn parameters by name, recorded runs by
index): dicts whose missing key says what there is, not a bare ``KeyError: 'rms'``."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, Union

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
        raise UnknownKeyError(f"no {self.one} {key!r}; {there}", self.table, keys or "none", key)
