"""The package's layering: data flows one way, and no module imports a later layer.

Every module of ``kinoreach`` has a rank in :data:`LAYERS` (a package's modules share
the package's rank). A module may import a module of a lower rank, or of its own
package when the package's internal imports form no cycle. Imports under
``if TYPE_CHECKING:`` count like any other (a type hint on a later layer is still a
dependency on it), and so do imports inside functions (a lazy import is how a cycle
hides).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import kinoreach

ROOT = Path(kinoreach.__file__).parent

#: lowest layer first: core -> model (robot, path, dynamics, limits) -> X and X_T ->
#: extreme trajectories -> controller, trajectories, closed loop -> reach-avoid set ->
#: plans -> files and figures -> applications
LAYERS = [
    "_version", "errors", "tolerances", "_util", "engine",
    "model", "xset", "flow", "motion", "reachavoid", "plan", "io", "app", "__main__",
]


def _modules() -> dict[str, Path]:
    out = {}
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT).with_suffix("")
        parts = [p for p in rel.parts if p != "__init__"]
        out[".".join(parts)] = f
    return out


def _rank(module: str) -> int:
    head = module.split(".")[0]
    if head not in LAYERS:
        raise AssertionError(f"module kinoreach.{module} has no layer: add {head!r} to LAYERS")
    return LAYERS.index(head)


def _imports(module: str, path: Path) -> set[str]:
    """kinoreach modules imported by ``module``, TYPE_CHECKING blocks included."""
    tree = ast.parse(path.read_text())
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                target = [*base, *(node.module.split(".") if node.module else [])]
            elif node.module and node.module.split(".")[0] == "kinoreach":
                target = node.module.split(".")[1:]
            else:
                target = None
            if target is not None:
                names = [a.name for a in node.names]
                for name in names:  # "from . import robots" imports a module
                    cand = ".".join([*target, name])
                    found.add(cand if cand in MODULES else ".".join(target))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "kinoreach":
                    found.add(".".join(a.name.split(".")[1:]))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {m for m in found if m != module}


MODULES = _modules()


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m))
def test_module_imports_only_lower_layers(module):
    rank = _rank(module)
    for target in _imports(module, MODULES[module]):
        assert target != "", f"kinoreach.{module} imports the package root (import the module itself)"
        t_rank = _rank(target)
        same_package = target.split(".")[0] == module.split(".")[0]
        assert t_rank < rank or same_package, (
            f"kinoreach.{module} (layer {LAYERS[rank]}) imports kinoreach.{target} "
            f"from a later layer ({LAYERS[t_rank]})")


def test_no_import_cycle():
    graph = {m: _imports(m, f) for m, f in MODULES.items() if m}
    state: dict[str, int] = {}

    def dfs(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in graph.get(m, ()):
            if t not in graph:
                continue
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t] if t in stack else [m, t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if not state.get(t):
                dfs(t, [*stack, t])
        state[m] = 2

    for m in graph:
        if not state.get(m):
            dfs(m, [m])


def test_checker_catches_a_back_import(tmp_path):
    """The check itself can fail: a control module importing the algorithm is flagged."""
    f = tmp_path / "control.py"
    f.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                 "    from ..reachavoid import ReachAvoidSet\n")
    assert "reachavoid" in _imports("motion.control", f)
    assert _rank("reachavoid") > _rank("motion.control")


# ------------------------------------------------------------------ sizes (issue #22)
#: the sizes a module and a class stay under, and the package root's and its
#: subpackages' counts: a module past 700 lines or a class past 250 holds two concepts
MAX_MODULE_LINES, MAX_CLASS_LINES, MAX_ROOT_MODULES, MIN_SUBPACKAGES = 700, 250, 8, 6


def test_no_module_is_too_long():
    long = {m: n for m, f in MODULES.items()
            if (n := len(f.read_text().splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_no_class_is_too_long():
    long = {}
    for m, f in MODULES.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ClassDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_CLASS_LINES:
                    long[f"{m}.{node.name}"] = n
    assert long == {}


def test_the_root_holds_few_modules_and_the_roles_are_subpackages():
    root = [f for f in ROOT.glob("*.py")]
    packages = [d for d in ROOT.iterdir() if (d / "__init__.py").is_file()]
    assert len(root) <= MAX_ROOT_MODULES, sorted(f.name for f in root)
    assert len(packages) >= MIN_SUBPACKAGES, sorted(d.name for d in packages)
