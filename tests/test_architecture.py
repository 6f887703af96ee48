"""The package's shape (docs/architecture.md): layers, no import circles, private names.

Every import statement of every module counts, lazy ones inside functions included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "tracopt"

#: Layer of each top-level part of the package and the layers it may import
#: (docs/architecture.md). A part not listed here is a failure of this test.
LAYERS = {
    "common": set(),
    "parallel": {"common"},
    "optim": {"common"},
    "model": {"common"},
    "numeric": {"model", "parallel", "common"},
    "limits": {"numeric", "model", "optim", "parallel", "common"},
    "design": {"limits", "numeric", "model", "optim", "parallel", "common"},
    "estimation": {"limits", "numeric", "model", "optim", "parallel", "common"},
    "mpc": {"limits", "numeric", "model", "optim", "parallel", "common"},
    "app": {"mpc", "design", "estimation", "limits", "numeric", "model", "optim", "parallel",
            "common"},
}
#: The facade (tracopt/__init__.py, __main__.py) hands names on and may import anything.
FACADE = {"tracopt", "tracopt.__main__"}


def _modules() -> dict[str, Path]:
    out = {}
    for f in PACKAGE.rglob("*.py"):
        rel = f.relative_to(PACKAGE.parent).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _imports(name: str):
    """(target module, imported names, line) of every import in module ``name``."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, (), node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if _is_package(name) else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield target, tuple(a.name for a in node.names), node.lineno


def _dependencies(name: str) -> set[str]:
    """The tracopt modules that ``name`` imports (a submodule imported by name counts)."""
    deps = set()
    for target, names, _ in _imports(name):
        subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
        if len(subs) < max(len(names), 1) and target in MODULES:
            deps.add(target)  # some name comes from the module (or package) itself
        deps.update(subs)
    deps.discard(name)
    return deps


def _part(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(m) for m in MODULES if m not in FACADE}
    assert parts <= set(LAYERS), f"parts without a layer: {sorted(parts - set(LAYERS))}"


def test_no_import_circles():
    # a package's __init__ only hands names on: edges into it do not count
    graph = {m: {d for d in _dependencies(m) if not _is_package(d)} for m in MODULES}
    index, low, stack, on, circles = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(" <-> ".join(sorted(comp)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_layers_import_only_lower_layers():
    bad = []
    for m in sorted(MODULES):
        if m in FACADE:
            continue
        own = _part(m)
        for d in _dependencies(m):
            other = _part(d)
            if d in FACADE or (other != own and other not in LAYERS[own]):
                bad.append(f"{m} imports {d} ({own} may import {sorted(LAYERS[own])})")
    assert not bad, "\n".join(bad)


def _scope(name: str) -> str:
    """Where a private name of module ``name`` may be used: its subpackage (or itself)."""
    parts = name.split(".")
    if _is_package(name):
        return name
    return ".".join(parts[:-1]) if len(parts) > 2 else name


def test_private_names_stay_in_their_module_or_subpackage():
    bad = []
    for m in sorted(MODULES):
        tree = ast.parse(MODULES[m].read_text(encoding="utf-8"))
        aliases = {}
        for target, names, line in _imports(m):
            for n in names:
                full = f"{target}.{n}"
                if n.startswith("_") and not n.startswith("__") and target in MODULES:
                    if not (m == _scope(target) or m.startswith(_scope(target) + ".")):
                        bad.append(f"{m}:{line} imports {target}.{n}")
                if full in MODULES:
                    aliases[n] = full
                if n.startswith("_") and full in MODULES and not n.startswith("__"):
                    if not (m == _scope(full) or m.startswith(_scope(full) + ".")):
                        bad.append(f"{m}:{line} imports the private module {full}")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                target = aliases[node.value.id]
                if not (m == _scope(target) or m.startswith(_scope(target) + ".")):
                    bad.append(f"{m}:{node.lineno} uses {target}.{node.attr}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_is_short_enough_to_read(name):
    lines = MODULES[name].read_text(encoding="utf-8").count("\n")
    assert lines <= 600, f"{name}: {lines} lines; split it (style.md: ~600 at most)"


def test_dask_is_imported_only_when_asked():
    # import dask.distributed costs ~1 s: only tracopt.parallel.cluster may import it,
    # and only inside its functions (when a sweep is given scheduler=)
    bad = []
    for m in sorted(MODULES):
        tree = ast.parse(MODULES[m].read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            if any(n.split(".")[0] in ("dask", "distributed") for n in names):
                if m != "tracopt.parallel.cluster" or node.col_offset == 0:
                    bad.append(f"{m}:{node.lineno}")
    assert not bad, "dask imported at module level or outside tracopt.parallel.cluster: " \
        + ", ".join(bad)
