"""The modules' dependencies. Rust, read from the ``crate::`` paths of ``src/``: no cycle
between the top-level modules beyond the known ones listed here (each a defect to
remove, never to add to), and the controllers (``control/``) never reach up into what
drives them (the engine, one run, studies, the step API); no Rust source is over 650
lines (one concept per file). Python, read from the ``import`` statements of
``python/smpc_rs`` (those inside functions too; not those under ``if TYPE_CHECKING:``,
which never run): no cycle at all, and the library never imports the applications
(``smpc_rs.apps``)."""

import ast
import re
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGE = Path(__file__).resolve().parents[2] / "python" / "smpc_rs"

# What drives the controllers: control/ must not import these.
ABOVE_CONTROL = {"engine", "sim", "montecarlo", "step_api", "python"}

# Cycles there are today, as sorted module rings (issue #23: error.rs formats messages
# with helpers that live in expr/ and surface.rs). Remove an entry when its cycle is
# gone.
KNOWN_CYCLES = {
    ("error", "expr"),
    ("error", "surface"),
}


def top_module(path):
    first = path.relative_to(SRC).parts[0]
    return first.removesuffix(".rs")


def root_reexports():
    """``crate::Name`` paths through lib.rs's ``pub use module::{Name, ..}``."""
    lib = (SRC / "lib.rs").read_text(encoding="utf-8")
    names = {}
    for module, items in re.findall(r"pub use (\w+)::\{?([\w, ]+)\}?;", lib):
        for item in items.split(","):
            names[item.strip()] = module
    return names


def code_of(path):
    """The file's code without comments, string literals and its unit tests."""
    text = path.read_text(encoding="utf-8")
    # Comments, strings and character literals in one scan, so that each hides the others.
    text = re.sub(r"//[^\n]*|\"(?:\\[\s\S]|[^\"\\])*\"|'(?:\\.|[^'\\])'", " ", text)
    return re.sub(r"#\[cfg\(test\)\]\s*mod tests\s*\{.*", "", text, flags=re.S)


def is_test_file(path):
    return path.name == "tests.rs" or "tests" in path.relative_to(SRC).parts[:-1]


def module_graph():
    """``{module: {dependency: [files]}}`` over the top-level modules of ``src/``."""
    modules = {top_module(p) for p in SRC.iterdir() if p.suffix == ".rs" or p.is_dir()}
    reexports = root_reexports()
    graph = {}
    for path in sorted(SRC.rglob("*.rs")):
        me = top_module(path)
        if me == "lib" or is_test_file(path):
            continue
        for name in re.findall(r"\bcrate::(\w+)", code_of(path)):
            target = name if name in modules else reexports.get(name)
            if target is None:
                raise AssertionError(f"{path}: crate::{name} is neither a module nor a root re-export")
            if target != me:
                graph.setdefault(me, {}).setdefault(target, set()).add(str(path.relative_to(SRC)))
    return graph


def cycles(graph):
    """Every elementary cycle, as the tuple of its sorted modules (small graph: plain DFS)."""
    found = set()

    def walk(start, node, path):
        for nxt in graph.get(node, {}):
            if nxt == start:
                found.add(tuple(sorted(path)))
            elif nxt not in path and nxt > start:
                walk(start, nxt, path + [nxt])

    for start in graph:
        walk(start, start, [start])
    return found


def test_the_graph_is_read_from_the_sources():
    graph = module_graph()
    assert "control" in graph["engine"] and "control" in graph["sim"]
    assert "control" in graph["step_api"] and "cpu" in graph["step_api"]


def test_no_new_module_cycle():
    graph = module_graph()
    found = cycles(graph)
    new = found - KNOWN_CYCLES
    detail = {c: {a: sorted(graph[a][b]) for a in c for b in c if b in graph.get(a, {})} for c in new}
    assert not new, f"module cycles: {detail}"
    assert KNOWN_CYCLES <= found, f"gone, remove from KNOWN_CYCLES: {KNOWN_CYCLES - found}"


def test_control_does_not_import_what_drives_it():
    graph = module_graph()
    up = {m: sorted(files) for m, files in graph.get("control", {}).items() if m in ABOVE_CONTROL}
    assert not up, f"control/ imports {up}"


def test_cycle_detection_finds_rings():
    assert cycles({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}}) == {("a", "b", "c")}
    assert cycles({"a": {"b": 1}, "b": {}}) == set()


# Rust sources over the limit today, another change's to split (issue #23); none since
# src/expr.rs became src/expr/.
LONG_FILES: set[str] = set()
MAX_LINES = 650


def test_no_rust_source_over_650_lines():
    long = {}
    for path in SRC.rglob("*.rs"):
        lines = path.read_text(encoding="utf-8").count("\n")
        name = str(path.relative_to(SRC))
        if lines > MAX_LINES:
            long[name] = lines
    assert set(long) <= LONG_FILES, f"over {MAX_LINES} lines: {long}"
    assert LONG_FILES <= set(long), f"now short, remove from LONG_FILES: {LONG_FILES - set(long)}"


def python_module(path):
    """``smpc_rs.apps.cli`` for ``python/smpc_rs/apps/cli.py``; a package by its ``__init__``."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_that_run(tree):
    """The import statements of a module, at any depth, but for ``if TYPE_CHECKING:`` blocks."""
    found = []

    def walk(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
                for other in child.orelse:
                    walk(other)
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            walk(child)

    walk(tree)
    return found


def python_graph():
    """``{module: {imported module: [line numbers]}}`` over ``smpc_rs``'s own modules. ``from
    . import name`` is an edge to the submodule ``name`` if there is one, else to the package;
    an edge to the package itself (``smpc_rs``, which imports the library) counts too."""
    paths = {python_module(p): p for p in PACKAGE.rglob("*.py")}
    modules = set(paths) | {python_module(p) for p in PACKAGE.rglob("*.pyi")}  # _core: compiled
    graph = {}
    for me, path in paths.items():
        package = me if path.name == "__init__.py" else me.rpartition(".")[0]
        for node in imports_that_run(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
                source = ".".join(base + ([node.module] if node.module else []))
                targets = [
                    f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules else source for alias in node.names
                ]
            for target in targets:
                if target in paths and target != me:
                    graph.setdefault(me, {}).setdefault(target, []).append(node.lineno)
    return graph


def test_the_python_graph_is_read_from_the_sources():
    graph = python_graph()
    assert "smpc_rs._args" in graph["smpc_rs._montecarlo"], "a top-level import"
    assert "smpc_rs.plotting" in graph["smpc_rs._simulate"], "an import inside a method (plot())"
    assert "smpc_rs.apps.example" in graph["smpc_rs.apps.cli"], "an import between the applications"
    assert "smpc_rs.interop.control" not in graph["smpc_rs"], "an optional import, not made by the package"
    assert "smpc_rs._simulate" not in graph["smpc_rs.plotting"], "annotations only (TYPE_CHECKING)"


def test_no_python_import_cycle():
    graph = python_graph()
    found = cycles(graph)
    ring = {m for c in found for m in c}
    detail = {a: {b: lines for b, lines in graph[a].items() if b in ring} for a in sorted(ring)}
    assert not found, f"import cycles {sorted(found)}; their imports (module: imported module: lines): {detail}"


def test_the_library_does_not_import_the_applications():
    graph = python_graph()
    up = {
        m: sorted(t for t in deps if t.startswith("smpc_rs.apps"))
        for m, deps in graph.items()
        if not m.startswith("smpc_rs.apps")
    }
    assert not {m: t for m, t in up.items() if t}, f"the library imports the applications: {up}"
    code = "import sys, smpc_rs; print(sorted(m for m in sys.modules if m.startswith('smpc_rs.apps')))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]", "import smpc_rs loads none of the applications"


def test_the_library_documentation_does_not_send_users_into_the_applications():
    """A library docstring's example imports only the library (``smpc_rs.apps`` is the
    command line's and the studies', not an API to build on)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "apps" in path.relative_to(PACKAGE).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                doc = ast.get_docstring(node) or ""
                if "smpc_rs.apps" in doc or re.search(r"from \.+apps\b", doc):
                    found.append(f"{path.relative_to(PACKAGE)}: {getattr(node, 'name', '<module>')}")
    assert not found, found
