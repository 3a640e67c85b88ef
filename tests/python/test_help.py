"""What ``help()`` shows at the Python prompt, and the API reference builds from the same
docstrings: every constructor parameter of the controllers and plants described (a
compiled class's by its getter's docstring), no Rust doc-link syntax, the Python
signature rather than ``*args, **kwargs``, and no ``__dict__`` on the controllers."""

from __future__ import annotations

import inspect
import json
import pickle
import pydoc
import re
import subprocess
import sys
from pathlib import Path

import pytest

import smpc_rs as sr
from smpc_rs import _core
from smpc_rs._docstrings import plain

ROOT = Path(__file__).resolve().parents[2]

#: The controllers whose parameters the core documents by its getters.
CORE_FRONTS = [sr.SMPC, sr.ReachingLawSMC]
#: The built-in plants, whose parameters (names, defaults, docs) come from the core's list.
CORE_PLANTS = [getattr(sr.models, kind) for kind in _core.PLANT_PARAMS]
#: The classes whose docstrings carry a hand-written Parameters section.
WRITTEN = [sr.BoundaryLayerSMC, sr.models.PythonPlant]


def help_text(cls: type) -> str:
    return pydoc.render_doc(cls, renderer=pydoc.plaintext)


def parameters_section(text: str) -> list[tuple[str, list[str]]]:
    """The rows ``(head, body lines)`` of the (only) numpydoc Parameters section of ``help``'s
    text (the class docstring, indented by pydoc's `` |  ``)."""
    lines = [line[4:] if line.startswith(" |  ") else line for line in text.splitlines()]
    starts = [i for i in range(len(lines) - 1) if lines[i] == "Parameters" and lines[i + 1] == "----------"]
    assert len(starts) == 1, starts
    rows: list[tuple[str, list[str]]] = []
    for line in lines[starts[0] + 2 :]:
        if not line.strip() or line.startswith("|") or (line[0] != " " and rows and line.endswith("---")):
            break
        if line[0] != " ":
            rows.append((line, []))
        else:
            rows[-1][1].append(line.strip())
    return rows


def row_names(head: str) -> list[str]:
    """``u_min, u_max : float, optional`` -> ``["u_min", "u_max"]``; ``gamma, default 0.5``
    -> ``["gamma"]``."""
    names = head.split(" : ")[0].split(", ")
    return [n for n in names if not n.startswith("default ")]


@pytest.mark.parametrize("cls", CORE_FRONTS, ids=lambda c: c.__name__)
def test_help_of_a_controller_describes_every_parameter_by_its_getter(cls):
    text = help_text(cls)
    rows = parameters_section(text)
    params = inspect.signature(cls).parameters
    assert [row_names(head) for head, _ in rows] == [[name] for name in params]
    core = getattr(_core, cls.__name__)
    for (head, body), p in zip(rows, params.values()):
        getter_doc = inspect.cleandoc(getattr(core, p.name).__doc__)
        assert body == [line.strip() for line in getter_doc.splitlines()], p.name
        assert head == (p.name if p.default is p.empty else f"{p.name}, default {p.default!r}")
    # The class's own description comes first, as the core has it (its links made plain).
    first = inspect.cleandoc(core.__doc__).splitlines()[0]
    assert first in text


@pytest.mark.parametrize("cls", CORE_PLANTS, ids=lambda c: c.__name__)
def test_help_of_a_builtin_plant_describes_every_parameter_as_the_core_does(cls):
    rows = parameters_section(help_text(cls))
    want = [
        (f"{name} : float, default {default!r}", plain(doc).splitlines())
        for name, default, doc in _core.PLANT_PARAMS[cls.__name__]
    ]
    assert rows == want


@pytest.mark.parametrize("cls", CORE_FRONTS + CORE_PLANTS + WRITTEN, ids=lambda c: c.__name__)
def test_help_shows_the_python_signature_and_no_rust_syntax(cls):
    text = help_text(cls)
    assert "[`" not in text and "*args" not in text and "**kwargs" not in text and "'Any'" not in text
    names = [n for head, _ in parameters_section(text) for n in row_names(head)]
    init = cls.__init__ if "__init__" in vars(cls) else cls
    assert names == [n for n in inspect.signature(init).parameters if n != "self"]
    signature = str(inspect.signature(cls)).split(" -> ")[0]
    assert f"{cls.__name__}{signature}" in text.replace("\n |  ", "")


@pytest.mark.parametrize("cls", CORE_FRONTS + [sr.BoundaryLayerSMC], ids=lambda c: c.__name__)
def test_a_controller_has_no_instance_dict_and_still_pickles(cls):
    text = help_text(cls)
    assert "__dict__" not in text and "__weakref__" not in text and "__signature__ =" not in text
    core = getattr(_core, cls.__mro__[-2].__name__)
    assert f"smpc_rs._core.{core.__name__}" in text  # the MRO names the core's class apart from its face
    args = dict(lam=[-0.5], gamma=0.3) if core is _core.SMPC else dict(lam=[-0.5], q=5.0, eps=0.1, ts=0.1, phi=0.2)
    ctrl = cls(**args)
    assert not hasattr(ctrl, "__dict__")
    with pytest.raises(AttributeError):
        ctrl.gama = 0.3  # a misspelt attribute is refused, not kept on the side
    back = pickle.loads(pickle.dumps(ctrl))
    assert type(back) is cls and back.params == ctrl.params
    # The core's own class pickles too: by the module it now names.
    plain_core = core(**{k: v for k, v in ctrl.params.items() if k in inspect.signature(core).parameters})
    assert type(pickle.loads(pickle.dumps(plain_core))) is core


def test_rustdoc_links_become_plain_code():
    assert plain("run as [`SmpcRate`] and [`SmpcHorizon`].") == "run as `SmpcRate` and `SmpcHorizon`."
    assert plain("see [`Plan`](crate::control::plan::Plan)") == "see `Plan`"
    # Python's and Markdown's brackets stay: an interval, a list, a link with its text.
    kept = "in [0, 1), [a, b] or [the site](https://example.org) and `x[0]`"
    assert plain(kept) == kept
    assert plain("\n    indented\n      more\n") == "indented\n  more"


#: The site's view of the compiled classes (griffe with the extension and mkdocs.yml's
#: ``allow_inspection``, smpc_rs imported before as the site's hooks do), printed as JSON:
#: per object (its path in the package), its Parameters tables and __init__.
GRIFFE = """
import json, sys
import griffe
import smpc_rs
ext = griffe.load_extensions(sys.argv[1] + ":CoreDocstrings")
inspection, style = sys.argv[3] == "true", sys.argv[4]
pkg = griffe.load("smpc_rs", search_paths=[sys.argv[2]], extensions=ext, allow_inspection=inspection, docstring_parser=style)
rows = lambda sections: [[[p.name, str(p.annotation), str(p.default)] for p in s.value] for s in sections if s.kind.value == "parameters"]
out = {}
for path in sys.argv[5:]:
    stub = pkg[path]
    out[path] = dict(
        doc=stub.docstring.value,
        tables=rows(stub.docstring.parse(style)),
        # as a member of a module's page (the page of an object itself reparses it)
        member_tables=rows(stub.docstring.parsed),
        init=[[p.name, str(p.annotation), str(p.default)] for p in list(stub.members["__init__"].parameters)[1:]],
    )
print(json.dumps(out))
"""


def test_the_reference_gets_one_parameters_table_with_the_stub_types():
    """The griffe extension of the site documents the stub's class with the same function:
    one Parameters section, each parameter with the stub's annotation, in the signature's
    order."""
    site = site_view([f"_core.{kind}" for kind in _core.CONTROLLER_KINDS])
    for name in _core.CONTROLLER_KINDS:
        page = site[f"_core.{name}"]
        assert len(page["tables"]) == 1
        assert [row[:2] for row in page["tables"][0]] == [row[:2] for row in page["init"]]
        assert [n for n, _, _ in page["init"]] == list(inspect.signature(getattr(_core, name)).parameters)
        assert "[`" not in page["doc"]
    assert "\ngamma : float, default 0.5\n" in site["_core.SMPC"]["doc"]


def test_the_reference_shows_each_builtin_plants_signature_and_parameters_from_the_core():
    """griffe reads models.py without running it: the extension gives each built-in plant
    its runtime docstring and signature, so its page shows the core's parameters."""
    site = site_view([f"models.{kind}" for kind in _core.PLANT_PARAMS])
    for kind, params in _core.PLANT_PARAMS.items():
        page = site[f"models.{kind}"]
        want = [[name, "float", repr(default)] for name, default, _ in params]
        assert page["init"] == want and page["tables"] == page["member_tables"] == [want], kind


def site_view(paths: list[str]) -> dict:
    """What the site's griffe makes of the objects at ``paths`` (``GRIFFE``)."""
    hook, python = ROOT / "docs/hooks/core_docstrings.py", ROOT / "python"
    config = (ROOT / "mkdocs.yml").read_text()
    inspection = re.search(r"^ *allow_inspection: (true|false)$", config, re.M)
    style = re.search(r"^ *docstring_style: (\w+)$", config, re.M)
    assert inspection is not None and style is not None, "mkdocs.yml says whether griffe inspects, and the style"
    argv = [sys.executable, "-c", GRIFFE, str(hook), str(python), inspection.group(1), style.group(1), *paths]
    run = subprocess.run(argv, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)
