"""Rebuilding compiled objects when unpickling them (process pools, Dask workers)."""

from typing import Any


def rebuild(cls: type, kwargs: dict) -> Any:
    """``cls(**kwargs)``: how controllers come back from a pickle (without warning again
    about a design warned about when it was built)."""
    from .analysis import quiet_design_warnings

    with quiet_design_warnings():
        return cls(**kwargs)


def rebuild_law(controller: Any, model: Any, batch: Any, state: dict) -> Any:
    """``controller.bind(model, batch)`` continued from ``state``: how bound laws come back
    from a pickle or ``copy.deepcopy``."""
    law = controller.bind(model, batch=batch)
    law.set_state(state)
    return law
