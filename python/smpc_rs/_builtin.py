"""The base of the built-in plants (``ShipCourse``, ...): each class is the core's model of
its name, its constructor and the ``Parameters`` section of its docstring built from the
core's list (``_core.PLANT_PARAMS``: per kind, each parameter's name, default and doc,
declared once in the model's ``named_params!``, ``src/plant/``), so that neither is
written again in Python."""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any

from . import _core
from ._docstrings import plain, with_parameters
from ._keywords import keywords_checked
from ._plant import Plant

__all__ = ["BuiltinModel"]


class BuiltinModel(Plant):
    """A built-in model of the core, in normal form (1).

    A class deriving from it directly is named as one of the core's models
    (``_core.PLANT_PARAMS``) and gets from the core its constructor (a parameter per
    model parameter, in declaration order, keyword or positional, with the core's
    default) and the ``Parameters`` section of its docstring; its own docstring says the
    rest (the equations, ``Raises``, ``Examples``). Its subclasses inherit both."""

    if TYPE_CHECKING:
        # What type checkers see of a generated constructor its class declares no names for.
        def __init__(self, *values: float, **params: float) -> None: ...

    def __init_subclass__(cls) -> None:
        """A class deriving from ``BuiltinModel`` directly gets its constructor and its
        ``Parameters`` from the core's model of its name (its subclasses inherit them)."""
        super().__init_subclass__()
        if BuiltinModel in cls.__bases__:
            kind = cls.__name__
            params = _core.PLANT_PARAMS[kind]
            cls._kind = kind
            cls.__init__ = _constructor(kind, params)  # type: ignore[method-assign]
            rows = [(name, "float", repr(default), doc) for name, default, doc in params]
            cls.__doc__ = with_parameters(plain(cls.__doc__), rows)


def _constructor(kind: str, params: list[tuple[str, float, str]]) -> Any:
    """The ``__init__`` of the model ``kind`` with parameters ``params`` (``(name, default,
    doc)``): its signature theirs (``help`` and ``inspect.signature`` show it), a misspelt
    keyword refused with the names there are (``keywords_checked``), the values given passed
    by name to the core, which fills in the rest with the same defaults."""
    positional = inspect.Parameter.POSITIONAL_OR_KEYWORD
    signature = inspect.Signature(
        [inspect.Parameter(name, positional, default=default, annotation=float) for name, default, _ in params],
        return_annotation=None,
    )

    def __init__(self: Plant, *values: float, **given: float) -> None:
        Plant.__init__(self, **signature.bind(*values, **given).arguments)

    self_param = inspect.Parameter("self", positional)
    __init__.__signature__ = signature.replace(parameters=[self_param, *signature.parameters.values()])  # type: ignore[attr-defined]
    __init__.__qualname__ = f"{kind}.__init__"
    __init__.__doc__ = f"A {kind} with the parameters given changed from the defaults."
    return keywords_checked(__init__)
