"""The controller classes, read from the core's registry (``_core.CONTROLLER_KINDS``):
every entry point accepts these and their Python subclasses (``BoundaryLayerSMC``)."""

from __future__ import annotations

from . import _core

#: The registered controller classes, in registry order.
CONTROLLERS: tuple[type, ...] = tuple(getattr(_core, kind) for kind in _core.CONTROLLER_KINDS)


def describe_controllers() -> str:
    """``smpc_rs.SMPC, ReachingLawSMC or BoundaryLayerSMC``: every controller class a user can pass."""
    names: list[str] = []

    def walk(cls: type) -> None:
        names.append(cls.__name__)
        subclasses: list[type] = type.__subclasses__(cls)
        for sub in subclasses:
            if sub.__module__.startswith("smpc_rs"):
                walk(sub)

    for cls in CONTROLLERS:
        walk(cls)
    return "smpc_rs." + (", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0])
