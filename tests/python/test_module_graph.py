"""The Rust modules' dependencies, read from the ``crate::`` paths of ``src/``: no cycle
between the top-level modules beyond the known ones listed here (each a defect to
remove, never to add to), and the controllers (``control/``) never reach up into what
drives them (the engine, one run, studies, the step API). And no Rust source is over 650
lines (one concept per file)."""

import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"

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
