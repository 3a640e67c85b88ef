"""The controller classes, read from the core's registry (``_core.CONTROLLER_KINDS``):
every entry point accepts these and their Python subclasses (``BoundaryLayerSMC``, and
``SMPC``, the public face of ``_core.SMPC`` that says when a design is unstable), and
the check of the arguments every entry point shares (plant, controller, model)."""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any, Callable, Optional

from . import _args, _core
from ._docstrings import class_doc
from ._keywords import keywords_checked, refuse_unknown
from ._plant import Plant, plant_argument
from .analysis import warn_if_unstable_design
from .statespace import engine_state
from .zero_dynamics import warn_if_unstable_at_start

#: The registered controller classes, in registry order.
CONTROLLERS: tuple[type, ...] = tuple(getattr(_core, kind) for kind in _core.CONTROLLER_KINDS)


def warn_at_model_origin(model: Any, stacklevel: int) -> None:
    """``bind``'s warning: ``ZeroDynamicsWarning`` if the origin of ``model`` (a plant),
    ``simulate``'s default start, is an equilibrium whose zero dynamics are unstable (the
    law sees no state before its first step). ``stacklevel`` 1 is the caller of this."""
    if isinstance(model, Plant):
        origin = "the model's origin (simulate's default start) is"
        warn_if_unstable_at_start(model, *engine_state(model, None, None), stacklevel=stacklevel + 2, start=origin)


def bind_unwarned(controller: Any, model: Any) -> Any:
    """``controller.bind(model)`` without the warning (a caller that warns at its own caller)."""
    core: Any = next(c for c in type(controller).__mro__ if c in CONTROLLERS)
    return core.bind(controller, model, None, None)


def _front(core: type[Any], on_new: Optional[Callable[[Any, int], None]] = None) -> type:
    """The public face of the core's controller class ``core`` (``smpc_rs.SMPC``, ...).

    The core's class, refusing a keyword it does not take with the names it has
    (``_keywords``) rather than pyo3's bare refusal; ``on_new(self, stacklevel)`` runs on
    each new controller (SMPC: ``analysis.warn_if_unstable_design``). ``bind`` is the core's,
    then warns as ``simulate`` does (``ZeroDynamicsWarning``) if the model's origin,
    ``simulate``'s default start, is an equilibrium with unstable zero dynamics: the law sees
    no state before its first step. Type checkers and the documentation read the core's
    signature and docs (the stub's) through the import below; ``help`` reads the core's
    docs with a ``Parameters`` section from its getters (``_docstrings.class_doc``), the
    signature on ``__new__``, no ``__dict__`` (``__slots__``) and the core's class as
    ``smpc_rs._core.SMPC`` (where it lives, and where pickle finds it)."""
    name = core.__name__
    signature = inspect.signature(core)
    core.__module__ = "smpc_rs._core"  # (the binding gives "smpc_rs": help read "class SMPC(SMPC)")

    def __new__(cls: type, *args: Any, **kwargs: Any) -> Any:
        refuse_unknown(name, signature.parameters, kwargs)
        self = core.__new__(cls, *args, **kwargs)
        if on_new is not None:
            on_new(self, 2)  # (on_new, this, the caller)
        return self

    cls_param = inspect.Parameter("cls", inspect.Parameter.POSITIONAL_OR_KEYWORD)
    __new__.__signature__ = signature.replace(parameters=[cls_param, *signature.parameters.values()])  # type: ignore[attr-defined]
    __new__.__qualname__ = f"{name}.__new__"
    __new__.__doc__ = f"A new {name}, refusing a misspelt keyword with the names there are."

    def bind(self: Any, model: Any, batch: Any = None, estimator: Any = None) -> Any:
        law = core.bind(self, model, batch, estimator)  # the core's checks first
        warn_at_model_origin(model, 3)  # (this, the keyword check, the caller)
        return law

    bind.__qualname__ = f"{name}.bind"
    bind.__signature__ = inspect.signature(core.bind)  # type: ignore[attr-defined]  # (help: not ``Any``s)
    bind.__doc__ = (core.bind.__doc__ or "") + (
        "\n\nWarns `ZeroDynamicsWarning` (as `simulate` does) if the model's origin is an "
        "equilibrium whose zero dynamics are unstable (`smpc_rs.analysis.zero_dynamics`)."
    )
    params = signature.parameters.values()
    rows = [(p.name, None, None if p.default is p.empty else repr(p.default)) for p in params]
    namespace = {
        "__doc__": class_doc(core, rows),
        "__slots__": (),
        "__module__": "smpc_rs",
        "__qualname__": name,
        "__new__": __new__,
        "bind": keywords_checked(bind),
    }
    return type(name, (core,), namespace)


if TYPE_CHECKING:
    from ._core import SMPC as SMPC
    from ._core import ReachingLawSMC as ReachingLawSMC
else:
    SMPC = _front(_core.SMPC, warn_if_unstable_design)
    ReachingLawSMC = _front(_core.ReachingLawSMC)  # (and the base of BoundaryLayerSMC)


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
