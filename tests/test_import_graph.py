"""The package's import graph, read with ``ast``: no module imports itself through others.

Every ``import``/``from … import`` of an ``imuedge`` module counts, including those inside functions
(they run later, but a circle still ties the modules together); imports under ``if TYPE_CHECKING``
do not run and are left out. A package's ``__init__`` counts as the package's module.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "imuedge"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in PACKAGE.rglob("*.py")}


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    # The deepest existing module of a dotted name ("imuedge.cli.predict.main" → "imuedge.cli.predict").
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped |= {id(child) for statement in node.body for child in ast.walk(statement)}
    return skipped


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        skipped = _type_checking_nodes(tree)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            if id(node) in skipped:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join([*anchor, base] if base else anchor)
                targets = [f"{base}.{alias.name}" for alias in node.names]
            for target in targets:
                if target.startswith("imuedge"):
                    resolved = _resolve(target, modules)
                    if resolved and resolved != name:
                        graph[name].add(resolved)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    # Tarjan's strongly connected components; every component of more than one module is a circle.
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_graph_sees_function_level_imports():
    graph = import_graph()
    assert "imuedge.cli.predict_job" in graph["imuedge.cli.predict"]  # imported inside predict_folder
    assert "imuedge.io" in graph["imuedge.cli.predict_job"]


def test_a_circle_is_found():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circle_in_the_package():
    assert _cycles(import_graph()) == []


def test_the_real_photo_package_is_the_top_application_layer():
    # imuedge.real stands on the core (the blur score of imuedge.blur_spectra, the IMU readers, the
    # methods); nothing below it imports it: only the command-line package (and real itself) may.
    graph = import_graph()
    users = {
        name
        for name, targets in graph.items()
        if any(t == "imuedge.real" or t.startswith("imuedge.real.") for t in targets)
    }
    below = sorted(name for name in users if not name.startswith(("imuedge.real", "imuedge.cli")))
    assert below == []
    assert (
        "imuedge.blur_spectra" in graph["imuedge.delay"] and "imuedge.blur_spectra" in graph["imuedge.real.time_offset"]
    )


def _imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_no_experiment_imports_the_command_line_package():
    # Issue 38 item 5: the experiments stand on the library, not on the commands' internals.
    offenders = {
        str(path.relative_to(ROOT)): sorted(n for n in _imported_modules(path) if n.startswith("imuedge.cli"))
        for path in sorted((ROOT / "experiments").rglob("*.py"))
    }
    assert not {path: names for path, names in offenders.items() if names}


def test_no_function_of_the_real_photo_package_is_longer_than_80_lines():
    # Issue 38 item 2: the real-photo run reads as steps.
    long = [
        f"{path.name}:{node.name} ({node.end_lineno - node.lineno + 1} lines)"
        for path in sorted((ROOT / "imuedge" / "real").glob("*.py"))
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.end_lineno - node.lineno + 1 > 80
    ]
    assert not long
