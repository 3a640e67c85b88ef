"""The docstrings of the compiled core's classes as Python shows them (``help(sr.SMPC)``)
and the documentation site does (``docs/hooks/core_docstrings.py``): the Rust doc comment
with rustdoc's link syntax made plain, and a constructor documented by its getters; and
the ``Parameters`` section of a docstring built from the core's parameters (the
controllers', the built-in plants')."""

from __future__ import annotations

import inspect
import re
from collections.abc import Sequence
from typing import Any, Optional

__all__ = ["plain", "class_doc", "with_parameters"]

#: A rustdoc intra-doc link, ``[`X`]`` or ``[`X`](path)``: ``X`` names a Rust item, which
#: neither Python nor the site can follow.
_RUSTDOC_LINK = re.compile(r"\[(`[^`\]]+`)\](?:\([^)\s]*\))?")

#: The numpydoc sections that come after ``Parameters``: the section goes before the first.
_LATER_SECTIONS = re.compile(
    r"^(?:Returns|Yields|Receives|Other Parameters|Raises|Warns|Warnings|See Also|Notes|References|Examples)\n-{3,}$",
    re.M,
)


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
    return with_parameters(doc, [(*row, getattr(cls, row[0]).__doc__) for row in params])


def with_parameters(doc: str, params: Sequence[tuple[str, Optional[str], Optional[str], Optional[str]]]) -> str:
    """``doc`` (plain) with a numpydoc ``Parameters`` section of ``params``, put where numpydoc
    has it: before the first of the sections that follow it (``Raises``, ``Examples``, ...),
    else at the end; ``doc`` itself if ``params`` is empty.

    ``params`` are ``(name, annotation, default, description)``: ``name : annotation, default
    default`` (an annotation or default of ``None`` is not shown) over the description made
    plain and indented."""
    if not params:
        return doc
    rows = []
    for name, annotation, default, description in params:
        head = name + (f" : {annotation}" if annotation is not None else "")
        head += f", default {default}" if default is not None else ""
        body = "\n".join(f"    {line}" for line in plain(description).splitlines())
        rows.append(f"{head}\n{body}")
    section = "Parameters\n----------\n" + "\n".join(rows)
    later = _LATER_SECTIONS.search(doc)
    if later is None:
        return f"{doc}\n\n{section}"
    return f"{doc[: later.start()]}{section}\n\n{doc[later.start() :]}"


def _is_property(cls: type, name: str) -> bool:
    """A Python ``property`` or a compiled class's (pyo3 ``#[getter]``: a getset descriptor)."""
    member: Any = inspect.getattr_static(cls, name, None)
    return isinstance(member, property) or inspect.isgetsetdescriptor(member)
