"""The package's layout follows the data's way (scan -> tunnel -> machine and scene ->
controllers -> environments -> recording -> pictures -> learning -> studies -> command line):
no module imports one from a later layer, there are no import cycles, and a module imports
another of the package inside a function only on the command line (to keep start-up fast)."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

from lhd_mujoco import paths

#: Layers in the data's order; a module may import its own layer and the ones before it.
LAYERS = [
    {"lhd_mujoco", "paths", "names", "config", "util"},
    {"tunnel"},
    {"machine"},
    {"control"},
    {"envs"},
    {"recording"},
    {"viz"},
    {"learning"},
    {"studies", "viewer"},
    {"cli"},
]


def _layer(module: str) -> int:
    parts = module.split(".")
    head = parts[1] if len(parts) > 1 else parts[0]
    for i, names in enumerate(LAYERS):
        if head in names:
            return i
    raise AssertionError(f"{module}: in no layer of {LAYERS}")


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(paths.PACKAGE_DIR.rglob("*.py")):
        rel = path.relative_to(paths.REPO_DIR).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = path
    return out


def _imports(path: Path) -> list[tuple[str, bool, int]]:
    """(module, inside a function, line) of every lhd_mujoco import in ``path``."""
    tree = ast.parse(path.read_text())
    found = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue  # typing only
            if isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                if child.module.startswith("lhd_mujoco"):
                    for alias in child.names:
                        sub = f"{child.module}.{alias.name}"
                        target = sub if sub in MODULES else child.module
                        found.append((target, inside, child.lineno))
            elif isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith("lhd_mujoco"):
                        found.append((alias.name, inside, child.lineno))
            visit(child, inside)

    visit(tree, False)
    return found


MODULES = _modules()


def test_every_module_is_in_a_layer_and_imports_only_earlier_layers() -> None:
    upward = []
    for name, path in MODULES.items():
        for target, _, line in _imports(path):
            if _layer(target) > _layer(name):
                upward.append(f"{path.name}:{line} {name} -> {target}")
    assert not upward, "imports from a later layer:\n" + "\n".join(upward)


def test_no_import_cycles() -> None:
    g = nx.DiGraph()
    for name, path in MODULES.items():
        g.add_node(name)
        for target, _, _ in _imports(path):
            if target != name and target in MODULES:
                g.add_edge(name, target)
    cycles = list(nx.simple_cycles(g))
    assert not cycles, f"import cycles: {cycles}"


def test_function_local_package_imports_only_on_the_command_line() -> None:
    local = [
        f"{path.relative_to(paths.REPO_DIR)}:{line} {target}"
        for name, path in MODULES.items()
        if _layer(name) < _layer("lhd_mujoco.cli")
        for target, inside, line in _imports(path)
        if inside
    ]
    assert not local, "function-local imports of the package outside cli/:\n" + "\n".join(local)


def test_the_layer_check_sees_a_violation(tmp_path) -> None:
    """The checker itself: an upward import in a module is found."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from lhd_mujoco.cli.main import main\n")
    assert _imports(bad) == [("lhd_mujoco.cli.main", True, 2)]
    assert _layer("lhd_mujoco.cli.main") > _layer("lhd_mujoco.tunnel.quality")
