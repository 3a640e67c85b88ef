"""A keyword a constructor or entry point does not take, refused with the names it does.

Python's own refusal (``ShipCourse.__init__() got an unexpected keyword argument 'KK'``) names
neither the parameters there are nor the one meant. The controllers, plants, estimators and
entry points refuse it instead with ``ArgumentTypeError`` (a ``TypeError``): ``"ShipCourse has
no parameter 'KK'; its parameters are ts, T, K, alpha; did you mean 'K'?"``, with ``.name``
the keyword given, ``.allowed`` the parameters and ``.value`` its value.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Iterable, Mapping
from typing import Any, Callable, TypeVar, cast

from ._args import did_you_mean
from .exceptions import ArgumentTypeError

__all__ = ["refuse_unknown", "keywords_checked"]

F = TypeVar("F", bound=Callable[..., Any])


def refuse_unknown(owner: str, known: Iterable[str], kwargs: Mapping[str, Any]) -> None:
    """Raises ``ArgumentTypeError`` for the first of ``kwargs`` that is none of ``owner``'s
    parameters ``known``, naming them and the closest ones."""
    known = list(known)
    for key, value in kwargs.items():
        if key not in known:
            listed = ", ".join(known)
            raise ArgumentTypeError(
                f"{owner} has no parameter {key!r}; its parameters are {listed}" + did_you_mean(key, known),
                key,
                f"a parameter of {owner} ({listed})",
                value,
            )


def keywords_checked(function: F) -> F:
    """``function`` (a function, or a class's ``__init__``/``__new__``, named after its class)
    refusing a keyword it does not take by ``refuse_unknown``; its signature is kept
    (``inspect.signature`` and the documentation read the original). A function taking
    ``**kwargs`` takes every keyword: it is returned as it is."""
    signature = inspect.signature(function)
    if any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
        return function
    passable = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    owner = function.__qualname__.removesuffix(".__init__").removesuffix(".__new__")
    names = list(signature.parameters)
    if "." in function.__qualname__ and names[:1] in (["self"], ["cls"]):
        names = names[1:]  # a method's own object, never a keyword
    known = [n for n in names if signature.parameters[n].kind in passable]
    allowed = frozenset(known)

    @functools.wraps(function)
    def checked(*args: Any, **kwargs: Any) -> Any:
        if not allowed.issuperset(kwargs):
            refuse_unknown(owner, known, kwargs)
        return function(*args, **kwargs)

    return cast(F, checked)
