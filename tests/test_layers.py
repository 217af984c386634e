"""The package's layers: every module imports only its own layer and the layers below it,
with no import cycles, and imports project modules inside functions only with a reason.

The layers, bottom to top (``docs/architecture.md`` says what lives in each)::

    core < cab < comfort < excitation < linear < model < controllers < sim < floquet
         < design < cli

``controllers`` is its own top-level package between cabctl's lower layers and its upper
ones. The top-level ``cabctl/__init__.py`` loads its public names on first use and belongs
to no layer; ``cabctl/__main__.py`` is the command line's.

Imports are read from the source (``ast``), at module level and inside functions alike, so
an upward import cannot hide in a function body.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: Bottom to top.
LAYERS = (
    "core",
    "cab",
    "comfort",
    "excitation",
    "linear",
    "model",
    "controllers",
    "sim",
    "floquet",
    "design",
    "cli",
)
RANK = {name: i for i, name in enumerate(LAYERS)}

#: What a function-level import of a project module must say on its line or the line
#: above: why it is not at module level (a measured import-time cost).
LAZY_MARK = "lazily"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    found = {}
    for package in ("cabctl", "controllers"):
        for path in sorted((ROOT / package).rglob("*.py")):
            found[_module_name(path)] = path
    return found


MODULES = _modules()


def layer_of(module: str) -> str | None:
    """The layer of a project module (None: the top-level facade ``cabctl``)."""
    parts = module.split(".")
    if parts[0] == "controllers":
        return "controllers"
    if module == "cabctl":
        return None
    if parts[1] == "__main__":
        return "cli"
    name = parts[1].removesuffix(".py")
    if name not in RANK:
        raise AssertionError(f"{module}: in no layer (add it to one of {', '.join(LAYERS)})")
    return name


def _target(module: str, node: ast.ImportFrom | ast.Import, is_package: bool) -> list[str]:
    """The project modules an import statement loads (the deepest module each name is)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] in ("cabctl", "controllers")]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        name = ".".join(base + ([node.module] if node.module else []))
    else:
        name = node.module or ""
    if name.split(".")[0] not in ("cabctl", "controllers"):
        return []
    out = []
    for alias in node.names:
        sub = f"{name}.{alias.name}"
        out.append(sub if sub in MODULES else name)
    return sorted(set(out))


def _imports() -> list[tuple[str, str, int, bool, str]]:
    """``(importer, imported, line, at module level, the line and the one above)``."""
    found = []
    for module, path in MODULES.items():
        source = path.read_text(encoding="utf-8")
        lines = source.splitlines()
        tree = ast.parse(source)
        top = {id(node) for node in tree.body}
        # imports under `if TYPE_CHECKING:` at module level count as module level
        for node in tree.body:
            if isinstance(node, ast.If):
                top |= {id(n) for n in ast.walk(node)}
        for node in ast.walk(tree):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            context = "\n".join(lines[max(0, node.lineno - 2) : node.end_lineno])
            for target in _target(module, node, path.name == "__init__.py"):
                found.append((module, target, node.lineno, id(node) in top, context))
    return found


IMPORTS = _imports()


def test_every_module_is_in_a_layer():
    for module in MODULES:
        layer_of(module)  # raises for a module in no layer


def test_no_module_imports_a_layer_above_its_own():
    upward = []
    for importer, imported, line, _, _ in IMPORTS:
        low, high = layer_of(importer), layer_of(imported)
        if low is not None and high is not None and RANK[high] > RANK[low]:
            upward.append(f"{MODULES[importer].relative_to(ROOT)}:{line}: {low} -> {high}")
    assert not upward, "imports that run upward:\n" + "\n".join(upward)


def test_controllers_import_nothing_of_cabctl_above_the_model():
    for importer, imported, line, _, _ in IMPORTS:
        if importer.startswith("controllers") and imported.startswith("cabctl"):
            assert RANK[layer_of(imported)] < RANK["controllers"], (importer, imported, line)


def test_nothing_imports_the_command_line():
    for importer, imported, line, _, _ in IMPORTS:
        if layer_of(imported) == "cli":
            assert layer_of(importer) == "cli", f"{importer}:{line} imports {imported}"


def test_there_are_no_import_cycles():
    """Tarjan's strongly connected components over every project import."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for importer, imported, *_ in IMPORTS:
        if imported in graph and imported != importer:
            graph[importer].add(imported)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_function_level_imports_of_project_modules_say_why():
    """A project module imported inside a function says why on that line or the one above
    (the word "lazily" and the cost it avoids); everything else is imported at the top."""
    unexplained = [
        f"{MODULES[importer].relative_to(ROOT)}:{line}: {imported}"
        for importer, imported, line, at_top, context in IMPORTS
        if not at_top and importer != "cabctl" and LAZY_MARK not in context
    ]
    assert not unexplained, "function-level imports without a reason:\n" + "\n".join(unexplained)


@pytest.mark.parametrize(
    "module", sorted(m for m in MODULES if not m.split(".")[-1].startswith("_"))
)
def test_every_public_module_declares_all(module):
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    names = {
        target.id
        for node in tree.body
        if isinstance(node, ast.Assign)
        for target in node.targets
        if isinstance(target, ast.Name)
    }
    assert "__all__" in names, f"{module} has no __all__"
