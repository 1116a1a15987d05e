"""The package's layering: data flows one way, and no module imports a later layer.

Every module of ``kinoreach`` has a rank in :data:`LAYERS` (a package's modules share
the package's rank). A module may import a module of a lower rank, or of its own
package when the package's internal imports form no cycle. Imports under
``if TYPE_CHECKING:`` are type hints only and are not counted; imports inside
functions are (a lazy import is how a cycle hides).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import kinoreach

ROOT = Path(kinoreach.__file__).parent

#: lowest layer first: robot model -> path -> path dynamics -> constraints -> problem
#: -> flow -> controller / reach-avoid set -> simulation -> outputs
LAYERS = [
    "_version", "errors", "tolerances", "_stderr", "_validation", "_files", "_rows", "roots",
    "model_check", "robot", "robots", "path", "dynamics", "limits", "xset",
    "problem", "target", "frozen", "flow", "control", "trajectory", "reachavoid", "retime",
    "_collocation", "simulate",
    "chain", "plot", "io", "batch", "cli", "__main__",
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


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(module: str, path: Path) -> set[str]:
    """kinoreach modules imported by ``module`` (outside TYPE_CHECKING blocks)."""
    tree = ast.parse(path.read_text())
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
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
    f.write_text("from .reachavoid import ReachAvoidSet\n")
    assert "reachavoid" in _imports("control", f)
    assert _rank("reachavoid") > _rank("control")
