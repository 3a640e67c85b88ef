"""Griffe extension: the compiled core's classes documented as Python sees them.

Griffe reads ``smpc_rs/_core.pyi`` statically (the signatures, checked by ``mypy.stubtest``),
but the docstrings live in the Rust bindings. This extension copies each runtime
``__doc__`` of ``smpc_rs._core`` onto the stub's objects (made plain, and a class's with a
``Parameters`` section from its getters, by ``smpc_rs._docstrings``: what ``help`` shows
too), and gives a class whose stub has only ``__new__`` an ``__init__`` of the same
parameters, so the reference shows ``SMPC(lam, gamma=0.5, ...)`` rather than
``__new__(*args, **kwargs)``. The built-in plants of ``smpc_rs.models`` get theirs from the
core at import (``smpc_rs._builtin``), which griffe does not run: each gets its runtime
docstring (with the ``Parameters`` section) and an ``__init__`` of its runtime signature.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any, Optional

import griffe

from smpc_rs._docstrings import class_doc, plain


class CoreDocstrings(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        if pkg.name != "smpc_rs" or "_core" not in pkg.members:
            return
        runtime = importlib.import_module("smpc_rs._core")
        for name, stub in pkg["_core"].members.items():
            if isinstance(stub, griffe.Class) and hasattr(runtime, name):
                _document_class(stub, getattr(runtime, name))
        models = importlib.import_module("smpc_rs.models")
        for kind in runtime.PLANT_PARAMS:
            _document_builtin_model(pkg["models"][kind], getattr(models, kind))
        # A Python subclass of a compiled class constructs in __new__ too (BoundaryLayerSMC).
        for module in pkg.modules.values():
            for member in module.members.values():
                if isinstance(member, griffe.Class) and not member.is_alias:
                    _init_from_new(member)

    # griffe 1 calls the hook by this name (griffe 2: on_package); every step above is idempotent.
    on_package_loaded = on_package


def _docstring(obj: griffe.Object, doc: Any) -> None:
    """``doc`` (made plain) as the docstring of ``obj``, parsed as the one it replaces would
    have been (a class documented among a module's members keeps the site's parser)."""
    if isinstance(doc, str) and doc.strip():
        old = obj.docstring
        parser = None if old is None else old.parser
        options = None if old is None else old.parser_options
        obj.docstring = griffe.Docstring(plain(doc), parent=obj, parser=parser, parser_options=options)


def _document_class(stub: griffe.Class, cls: type) -> None:
    for name, member in stub.members.items():
        if name in {"__new__", "__init__"} or member.is_alias:
            continue
        _docstring(member, getattr(getattr(cls, name, None), "__doc__", None))
    _init_from_new(stub)
    init = stub.members.get("__init__")
    params = list(init.parameters)[1:] if isinstance(init, griffe.Function) else []
    rows = [(p.name, _text(p.annotation), _text(p.default)) for p in params]
    _docstring(stub, class_doc(cls, rows))


def _document_builtin_model(cls: griffe.Class, runtime: type) -> None:
    """The static class ``cls`` of a built-in plant documented as its ``runtime`` class is:
    its docstring, and an ``__init__`` of its signature (each annotation and default as
    its text)."""
    _docstring(cls, runtime.__doc__)
    params = [griffe.Parameter("self", kind=griffe.ParameterKind.positional_or_keyword)]
    for p in list(inspect.signature(runtime.__init__).parameters.values())[1:]:
        annotation = None if p.annotation is p.empty else getattr(p.annotation, "__name__", str(p.annotation))
        default = None if p.default is p.empty else repr(p.default)
        params.append(
            griffe.Parameter(
                p.name, kind=griffe.ParameterKind(p.kind.description), annotation=annotation, default=default
            )
        )
    init = griffe.Function(
        "__init__", lineno=cls.lineno, endlineno=cls.endlineno, parameters=griffe.Parameters(*params), returns="None"
    )
    cls.set_member("__init__", init)


def _text(value: Any) -> Optional[str]:
    return None if value is None else str(value)


def _init_from_new(cls: griffe.Class) -> Optional[list[griffe.Parameter]]:
    """An ``__init__`` with the parameters of the class's own ``__new__`` (which mkdocstrings
    does not show as the class's signature); the parameters, or ``None`` if there is no such
    ``__new__``."""
    new = cls.members.get("__new__")
    if not isinstance(new, griffe.Function) or "__init__" in cls.members:
        return None
    params = list(new.parameters)
    init = griffe.Function(
        "__init__",
        lineno=new.lineno,
        endlineno=new.endlineno,
        parameters=griffe.Parameters(griffe.Parameter("self", kind=params[0].kind), *params[1:]),
        returns="None",
    )
    cls.set_member("__init__", init)
    return params[1:]
