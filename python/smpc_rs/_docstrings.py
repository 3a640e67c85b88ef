"""The docstrings of the compiled core's classes as Python shows them (``help(sr.SMPC)``)
and the documentation site does (``docs/hooks/core_docstrings.py``): the Rust doc comment
with rustdoc's link syntax made plain, and a constructor documented by its getters."""

from __future__ import annotations

import inspect
import re
from collections.abc import Sequence
from typing import Any, Optional

__all__ = ["plain", "class_doc"]

#: A rustdoc intra-doc link, ``[`X`]`` or ``[`X`](path)``: ``X`` names a Rust item, which
#: neither Python nor the site can follow.
_RUSTDOC_LINK = re.compile(r"\[(`[^`\]]+`)\](?:\([^)\s]*\))?")


def plain(doc: Optional[str]) -> str:
    """``doc`` dedented, each rustdoc link ``[`X`]`` / ``[`X`](path)`` as plain ```X```."""
    return _RUSTDOC_LINK.sub(r"\1", inspect.cleandoc(doc or ""))


def class_doc(cls: type, params: Sequence[tuple[str, Optional[str], Optional[str]]]) -> str:
    """The docstring of ``cls`` with a numpydoc ``Parameters`` section from its getters.

    ``params`` are the constructor's ``(name, annotation, default)`` (``None``: not shown).
    Each argument the class keeps as a property of the same name (``SMPC.gamma``) gets that
    property's docstring as its entry; the section is left out if the docstring has one
    already or if an argument is not kept as a property."""
    doc = plain(cls.__doc__)
    if "\nParameters\n---" in f"\n{doc}" or not all(_is_property(cls, name) for name, _, _ in params):
        return doc
    rows = []
    for name, annotation, default in params:
        head = name + (f" : {annotation}" if annotation is not None else "")
        head += f", default {default}" if default is not None else ""
        body = "\n".join(f"    {line}" for line in plain(getattr(cls, name).__doc__).splitlines())
        rows.append(f"{head}\n{body}")
    return f"{doc}\n\nParameters\n----------\n" + "\n".join(rows) if rows else doc


def _is_property(cls: type, name: str) -> bool:
    """A Python ``property`` or a compiled class's (pyo3 ``#[getter]``: a getset descriptor)."""
    member: Any = inspect.getattr_static(cls, name, None)
    return isinstance(member, property) or inspect.isgetsetdescriptor(member)
