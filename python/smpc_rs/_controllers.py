"""The controller classes, read from the core's registry (``_core.CONTROLLER_KINDS``):
every entry point accepts these and their Python subclasses (``BoundaryLayerSMC``, and
``SMPC``, the public face of ``_core.SMPC`` that says when a design is unstable), and
the check of the arguments every entry point shares (plant, controller, model)."""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any

from . import _args, _core
from ._plant import plant_argument
from .exceptions import ArgumentTypeError
from .statespace import refuse_unsupported

#: The registered controller classes, in registry order.
CONTROLLERS: tuple[type, ...] = tuple(getattr(_core, kind) for kind in _core.CONTROLLER_KINDS)


class _WarningSMPC(_core.SMPC):
    # The core's class, warning at construction (``analysis.UnstableDesignWarning``) when
    # the closed loop with the exact model is provably unstable: ``gamma (1 + sigma) > 1``
    # (past the boundary), for the one-step law without weight or limits (docs/theory.md, 4).
    # Public as ``smpc_rs.SMPC``; type checkers and the documentation read the core's
    # signature and docs (the stub's) through the import below.
    __doc__ = _core.SMPC.__doc__
    __signature__ = inspect.signature(_core.SMPC)
    __module__ = "smpc_rs"

    def __new__(cls, *args: Any, **kwargs: Any) -> _WarningSMPC:
        from .analysis import warn_if_unstable_design

        known = list(cls.__signature__.parameters)
        unknown = [k for k in kwargs if k not in known]
        if unknown:  # the names there are, and the one meant, rather than pyo3's bare refusal
            allowed = f"a parameter of SMPC ({', '.join(known)})"
            message = f"SMPC has no parameter {unknown[0]!r}; its parameters are {', '.join(known)}"
            raise ArgumentTypeError(
                message + _args.did_you_mean(unknown[0], known), unknown[0], allowed, kwargs[unknown[0]]
            )
        self = super().__new__(cls, *args, **kwargs)
        warn_if_unstable_design(self, stacklevel=2)
        return self


_WarningSMPC.__name__ = _WarningSMPC.__qualname__ = "SMPC"

if TYPE_CHECKING:
    from ._core import SMPC as SMPC
else:
    SMPC = _WarningSMPC


def describe_controllers() -> str:
    """``smpc_rs.SMPC, ReachingLawSMC or BoundaryLayerSMC``: every controller class a user can pass."""
    names: list[str] = []

    def walk(cls: type) -> None:
        if cls.__name__ not in names:  # (SMPC: the core's class and its public face)
            names.append(cls.__name__)
        subclasses: list[type] = type.__subclasses__(cls)
        for sub in subclasses:
            if sub.__module__.startswith("smpc_rs"):
                walk(sub)

    for cls in CONTROLLERS:
        walk(cls)
    return "smpc_rs." + (", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0])


def controller_argument(value: Any) -> None:
    """``value`` is one of the controllers every entry point accepts."""
    if not isinstance(value, CONTROLLERS):
        raise _args.wrong_type("controller", "an " + describe_controllers(), value)


def plant_and_controller(plant: Any, controller: Any, model: Any = None) -> None:
    """The arguments every entry point shares: a plant, a controller and an optional model."""
    plant_argument("plant", plant)
    plant_argument("model", model, optional=True)
    controller_argument(controller)
    refuse_unsupported(plant, controller, model)
