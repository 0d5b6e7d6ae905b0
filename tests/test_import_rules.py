"""The dependency rules of docs/design.md "Dependency rules", read from the source with `ast`.

Every module under `igx/` and `environments/` is parsed; every `import x` and `from x import y`
(relative ones resolved, imports inside functions included) is an edge from the module to what it
names: `from x import y` names the module `x.y` when there is one, else `x`. The rules:

- `environments` imports no part of `igx`;
- `igx.agents` imports neither `igx.runs` nor `igx.cli`;
- `igx.runs` imports neither `igx.cli` nor `igx.report`;
- `igx.report` imports neither `igx.agents` nor `torch`. For torch, an import counts when it is
  direct, or when the report imports an igx module (at any depth of the report's code) from which
  torch is reached through imports that run at module level, parent packages' `__init__` included:
  importing that module would load torch. Importing torch inside a function of a module the report
  never imports is not the report's concern.
- nothing below the CLI (`igx.agents`, `igx.runs`, `igx.report`) imports `igx.bench`;
- no import cycle between modules, counting imports that run when a module is imported (module
  level, class bodies and `try` blocks included; function bodies not). The whole tree is one graph,
  so a cycle between packages fails too, not only one inside a package.

A function-level import that would close a cycle if it were written at module level breaks nothing
at import time, but says two modules lean on each other. Decision: they fail too, so each one is
either removed by moving the shared thing to the module both may import, or stays deliberate and
visible here in `DELIBERATE_LAZY_CYCLES` with the reason it is lazy. The list is a set of import
edges; an entry that no longer exists fails, so the list cannot outlive the code.

On failure every violation prints as `module -> imported (line N)`.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("igx", "environments")

# (importer part, imported part): the importer's modules may not import the imported part's.
FORBIDDEN = (
    ("environments", "igx"),
    ("igx.agents", "igx.runs"),
    ("igx.agents", "igx.cli"),
    ("igx.runs", "igx.cli"),
    ("igx.runs", "igx.report"),
    ("igx.report", "igx.agents"),
    ("igx.report", "torch"),
    # the benchmarks sit on top: only the CLI drives them
    ("igx.agents", "igx.bench"),
    ("igx.runs", "igx.bench"),
    ("igx.report", "igx.bench"),
)
TORCH_FREE = "igx.report"

# Function-level imports that close a cycle: (importer, imported) -> why it is lazy, and for the
# ones that are a smell rather than a choice, what would remove it. None at present.
DELIBERATE_LAZY_CYCLES: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Import:
    importer: str
    imported: str
    line: int
    at_import_time: bool  # runs when the importer is imported (not inside a function)

    def __str__(self) -> str:
        return f"{self.importer} -> {self.imported} (line {self.line})"


def within(name: str, part: str) -> bool:
    return name == part or name.startswith(part + ".")


def module_files() -> dict[str, Path]:
    """Every module's dotted name and file; a package is named by its `__init__.py`."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if any(part.startswith(".") or part == "__pycache__" for part in parts):
                continue
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def absolute(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute name `from .x import y` refers to inside `module`."""
    if not node.level:
        return node.module or ""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


class ImportCollector(ast.NodeVisitor):
    """Each import of one module with its line, and whether it runs at the module's import."""

    def __init__(self, module: str, path: Path, modules: set[str]) -> None:
        self.module, self.path, self.modules = module, path, modules
        self.found: list[Import] = []
        self.depth = 0  # functions entered

    def visit_function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = visit_function

    def add(self, name: str, line: int) -> None:
        self.found.append(Import(self.module, name, line, self.depth == 0))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self.add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = absolute(self.module, self.path, node)
        for alias in node.names:
            submodule = f"{base}.{alias.name}"
            self.add(submodule if submodule in self.modules else base, node.lineno)


def all_imports() -> list[Import]:
    files = module_files()
    found = []
    for module, path in files.items():
        collector = ImportCollector(module, path, set(files))
        collector.visit(ast.parse(path.read_text(), filename=str(path)))
        found += collector.found
    return sorted(set(found), key=lambda i: (i.importer, i.line, i.imported))


def parents(name: str, modules: set[str]) -> list[str]:
    """The packages Python imports before `name` itself (those with an `__init__.py`)."""
    pieces = name.split(".")
    return [p for p in (".".join(pieces[:k]) for k in range(1, len(pieces))) if p in modules]


def loads_at_import(imports: list[Import], modules: set[str]) -> dict[str, set[str]]:
    """What importing each module runs: its module-level imports and their parent packages."""
    graph: dict[str, set[str]] = {module: set() for module in modules}
    for edge in imports:
        if edge.at_import_time:
            graph[edge.importer] |= {edge.imported, *parents(edge.imported, modules)}
    return graph


def path_to(graph: dict[str, set[str]], start: str, goal) -> list[str] | None:
    """A shortest chain of modules from `start` to a name `goal(name)` accepts, or None."""
    previous, frontier = {start: None}, [start]
    while frontier:
        following = []
        for name in frontier:
            if goal(name):
                chain = [name]
                while previous[chain[-1]] is not None:
                    chain.append(previous[chain[-1]])
                return chain[::-1]
            for nxt in sorted(graph.get(name, ())):
                if nxt not in previous:
                    previous[nxt] = name
                    following.append(nxt)
        frontier = following
    return None


def layer_violations(imports: list[Import]) -> list[str]:
    return [str(edge) for edge in imports for importer, imported in FORBIDDEN
            if within(edge.importer, importer) and within(edge.imported, imported)]


def torch_through_igx(imports: list[Import], modules: set[str]) -> list[str]:
    """The report's imports of igx modules outside the report whose import loads torch."""
    graph = loads_at_import(imports, modules)
    found = []
    for edge in imports:
        if within(edge.importer, TORCH_FREE) and edge.imported in modules and not within(edge.imported, TORCH_FREE):
            chain = path_to(graph, edge.imported, lambda name: within(name, "torch"))
            if chain:
                found.append(f"{edge}, which loads torch: {' -> '.join(chain)}")
    return found


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's components with more than one module, or one module importing itself."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components = []

    def visit(node: str) -> None:  # recursion depth is bounded by the module count
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set(stack[stack.index(node):])
            del stack[stack.index(node):]
            if len(component) > 1 or node in graph.get(node, ()):
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def internal_graph(imports: list[Import], modules: set[str], at_import_time_only: bool) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {module: set() for module in modules}
    for edge in imports:
        if edge.imported in modules and (edge.at_import_time or not at_import_time_only):
            graph[edge.importer].add(edge.imported)
    return graph


def cycle_edges(imports: list[Import], modules: set[str], at_import_time_only: bool) -> list[Import]:
    """The imports inside a cycle of the graph (module-level imports only, or every import)."""
    components = strongly_connected(internal_graph(imports, modules, at_import_time_only))
    return [edge for edge in imports for component in components
            if edge.importer in component and edge.imported in component
            and (edge.at_import_time or not at_import_time_only)]


@pytest.fixture(scope="module")
def imports() -> list[Import]:
    return all_imports()


@pytest.fixture(scope="module")
def modules() -> set[str]:
    return set(module_files())


def fail_with(violations: list[str], what: str) -> None:
    if violations:
        pytest.fail(f"{what}:\n" + "\n".join(violations), pytrace=False)


def test_the_parser_sees_the_imports_the_rules_are_about(imports, modules):
    """A guard on the reader itself: imports it must find, in each of its forms."""
    edges = {(edge.importer, edge.imported, edge.at_import_time) for edge in imports}
    assert ("igx.runs.registry", "igx.runs.records", True) in edges  # from igx.runs.records import ...
    assert ("environments", "environments.registration", True) in edges  # from environments import registration
    assert any(importer == "igx.cli.compare" and not top for importer, _, top in edges)  # inside functions
    assert any(within(importer, "igx.agents") and imported == "torch" for importer, imported, _ in edges)
    assert {"igx", "igx.runs", "igx.agents.loop", "environments.minigrid.vector"} <= modules


def test_relative_imports_resolve_to_absolute_names(tmp_path):
    package = tmp_path / "pkg" / "sub"
    package.mkdir(parents=True)
    source = "from . import sibling\nfrom .. import top\nfrom ..other import thing\n"
    collector = ImportCollector("pkg.sub.mod", package / "mod.py", {"pkg.sub.sibling", "pkg.top"})
    collector.visit(ast.parse(source))
    assert [edge.imported for edge in collector.found] == ["pkg.sub.sibling", "pkg.top", "pkg.other"]


def test_the_parts_import_only_what_the_dependency_rules_allow(imports):
    fail_with(layer_violations(imports), "imports the dependency rules forbid (docs/design.md)")


def test_the_report_reaches_no_torch_through_the_igx_modules_it_imports(imports, modules):
    fail_with(torch_through_igx(imports, modules), "the report imports igx modules that load torch")


def test_no_module_level_import_cycles(imports, modules):
    fail_with([str(edge) for edge in cycle_edges(imports, modules, at_import_time_only=True)],
              "import cycles at module level")


def test_function_level_imports_close_no_cycle_unless_listed_as_deliberate(imports, modules):
    lazy = [edge for edge in cycle_edges(imports, modules, at_import_time_only=False) if not edge.at_import_time]
    listed = {(edge.importer, edge.imported) for edge in lazy}
    fail_with([str(edge) for edge in lazy if (edge.importer, edge.imported) not in DELIBERATE_LAZY_CYCLES]
              + [f"{a} -> {b} (listed in DELIBERATE_LAZY_CYCLES, no longer imported)"
                 for a, b in DELIBERATE_LAZY_CYCLES if (a, b) not in listed],
              "function-level imports closing a cycle")


def test_a_cycle_is_found_where_there_is_one():
    """The cycle finder on a graph with one cycle and one edge leading into it."""
    edges = [Import("a", "b", 1, True), Import("b", "c", 2, True), Import("c", "a", 3, True),
             Import("d", "a", 4, True), Import("c", "d", 5, False)]
    found = cycle_edges(edges, {"a", "b", "c", "d"}, at_import_time_only=True)
    assert [str(edge) for edge in found] == ["a -> b (line 1)", "b -> c (line 2)", "c -> a (line 3)"]
    found_lazy = cycle_edges(edges, {"a", "b", "c", "d"}, at_import_time_only=False)
    assert {str(edge) for edge in found_lazy} - {str(edge) for edge in found} == {"d -> a (line 4)", "c -> d (line 5)"}
