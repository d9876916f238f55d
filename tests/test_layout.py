"""The package's layout, read from the source with ast: imports point one way, no cycles, nothing
imports ``analysis``, no function is too long.

The layers, lowest first (``eddy_drake/__init__.py`` says the same):

    common <- physics <- rig <- control, estimation, sensing <- scenario <- systems <- diagrams
           <- runs <- cli

A module may import its own layer and the layers below it.  Within the middle layer, control,
estimation and sensing are siblings: none of them imports another (each stands on physics and rig
alone).  ``systems/`` and ``diagrams/`` are folders of the repository installed as
``eddy_drake.systems`` and ``eddy_drake.diagrams``.  Lazy imports (inside a function) count like
any other.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The folders of the installed namespace and their dotted names.
PACKAGE_FOLDERS = {
    "eddy_drake": "eddy_drake",
    "systems": "eddy_drake.systems",
    "diagrams": "eddy_drake.diagrams",
}
#: Rank of each subpackage; a module may import only ranks <= its own (siblings: see SIBLINGS).
LAYERS = {
    "common": 0,
    "physics": 1,
    "rig": 2,
    "control": 3,
    "estimation": 3,
    "sensing": 3,
    "scenario": 4,
    "systems": 5,
    "diagrams": 6,
    "runs": 7,
    "cli": 8,
}
#: Subpackages of one rank that must not import each other.
SIBLINGS = {"control", "estimation", "sensing"}
MAX_FUNCTION_LINES = 120


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the installed namespace."""
    modules = {}
    for folder, dotted in PACKAGE_FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join([dotted, *parts])] = path
    return modules


MODULES = _modules()


def _imported(module: str, node) -> set[str]:
    """The dotted names one import statement reaches (``from a import b``: a.b if it is a module,
    else a)."""
    if isinstance(node, ast.Import):
        return {alias.name for alias in node.names}
    base = node.module or ""
    if node.level:
        package = module.split(".")
        if MODULES[module].name != "__init__.py":
            package = package[:-1]
        package = package[: len(package) - node.level + 1]
        base = ".".join(package + ([base] if base else []))
    return {
        f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
        for alias in node.names
    }


def _resolve(name: str) -> str | None:
    """The module of the namespace that an imported dotted name lives in (None: outside it)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _graph() -> dict[str, set[str]]:
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        targets = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                targets |= {_resolve(name) for name in _imported(module, node)}
        graph[module] = {t for t in targets if t and t != module}
    return graph


GRAPH = _graph()


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _cycles(graph) -> list[list[str]]:
    """Strongly connected sets of more than one module (Tarjan)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_namespace_is_read_whole():
    # The test reads the source folders, so a folder it misses would go unchecked.
    assert {_layer(m) for m in MODULES} - {None} == set(LAYERS)
    assert "eddy_drake.systems.eddy_wrench_plant" in MODULES
    assert "eddy_drake.diagrams.station" in MODULES
    assert "eddy_drake.scenario.schema" in GRAPH["eddy_drake.diagrams.station"]


def test_no_import_cycles():
    assert _cycles(GRAPH) == []


def test_imports_point_down_the_layers():
    wrong = []
    for module, targets in sorted(GRAPH.items()):
        source = _layer(module)
        for target in sorted(targets):
            layer = _layer(target)
            if source is None or layer is None or layer == source:
                continue
            if LAYERS[layer] > LAYERS[source] or (
                LAYERS[layer] == LAYERS[source] and {source, layer} <= SIBLINGS
            ):
                wrong.append(f"{module} imports {target}")
    assert wrong == []


@pytest.mark.slow
def test_the_package_does_not_import_analysis():
    offenders = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = _imported(module, node)
                if any(name == "analysis" or name.startswith("analysis.") for name in names):
                    offenders.append(module)
    assert offenders == []


@pytest.mark.slow
@pytest.mark.parametrize("folder", sorted(PACKAGE_FOLDERS))
def test_no_function_is_longer_than_the_limit(folder):
    long = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({lines})")
    assert long == [], f"functions over {MAX_FUNCTION_LINES} lines: {long}"
