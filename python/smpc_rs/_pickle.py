"""Rebuilding compiled objects when unpickling them (process pools, Dask workers)."""

from typing import Any


def rebuild(cls: type, kwargs: dict) -> Any:
    """``cls(**kwargs)``: how controllers come back from a pickle."""
    return cls(**kwargs)
