"""The controller classes, read from the core's registry (``_core.CONTROLLER_KINDS``):
every entry point accepts these and their Python subclasses (``BoundaryLayerSMC``, and
``SMPC``, the public face of ``_core.SMPC`` that says when a design is unstable), and
the check of the arguments every entry point shares (plant, controller, model)."""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any

from . import _args, _core
from ._keywords import refuse_unknown
from ._plant import plant_argument

#: The registered controller classes, in registry order.
CONTROLLERS: tuple[type, ...] = tuple(getattr(_core, kind) for kind in _core.CONTROLLER_KINDS)


class _WarningSMPC(_core.SMPC):
    # The core's class, warning at construction (``analysis.UnstableDesignWarning``) when
    # the closed loop with the exact model is provably unstable: ``gamma (1 + sigma) > 1``
    # (past the boundary), for the one-step law without weight or limits (docs/theory.md, 4),
    # and refusing a keyword it does not take with the names it has (``_keywords``), rather
    # than pyo3's bare refusal. Public as ``smpc_rs.SMPC``; type checkers and the
    # documentation read the core's signature and docs (the stub's) through the import below.
    __doc__ = _core.SMPC.__doc__
    __signature__ = inspect.signature(_core.SMPC)
    __module__ = "smpc_rs"

    def __new__(cls, *args: Any, **kwargs: Any) -> _WarningSMPC:
        from .analysis import warn_if_unstable_design

        refuse_unknown("SMPC", _WarningSMPC.__signature__.parameters, kwargs)
        self = super().__new__(cls, *args, **kwargs)
        warn_if_unstable_design(self, stacklevel=2)
        return self


class _CheckedReachingLawSMC(_core.ReachingLawSMC):
    # The core's class refusing a keyword it does not take with the names it has, as SMPC's.
    # Public as ``smpc_rs.ReachingLawSMC`` (and the base of ``BoundaryLayerSMC``).
    __doc__ = _core.ReachingLawSMC.__doc__
    __signature__ = inspect.signature(_core.ReachingLawSMC)
    __module__ = "smpc_rs"

    def __new__(cls, *args: Any, **kwargs: Any) -> _CheckedReachingLawSMC:
        refuse_unknown("ReachingLawSMC", _CheckedReachingLawSMC.__signature__.parameters, kwargs)
        return super().__new__(cls, *args, **kwargs)


_WarningSMPC.__name__ = _WarningSMPC.__qualname__ = "SMPC"
_CheckedReachingLawSMC.__name__ = _CheckedReachingLawSMC.__qualname__ = "ReachingLawSMC"

if TYPE_CHECKING:
    from ._core import SMPC as SMPC
    from ._core import ReachingLawSMC as ReachingLawSMC
else:
    SMPC = _WarningSMPC
    ReachingLawSMC = _CheckedReachingLawSMC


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
