"""The layer rules of the package: imports only point down.

Data flows study -> problem (model, solvers) -> store -> report. Every ``import`` in every
module of ``sbtv`` (at module level or inside a function) is read from the source, so a
lazy import cannot hide an upward dependency.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "sbtv"

BASE = {"errors", "units", "conventions", "ratings", "style", "buffered"}
"""Bottom layer: plain definitions shared by every layer."""
ALLOWED: dict[str, set[str]] = {
    "errors": set(), "units": set(), "conventions": set(), "style": set(),
    "ratings": set(), "buffered": set(),
    "model": BASE,
    "solvers": BASE,
    "problem": BASE | {"model", "solvers"},
    "store": BASE,
    "api": BASE | {"model", "solvers", "problem"},
    "study": BASE | {"model", "solvers", "problem", "api", "store"},
    "report": BASE | {"store"},
    "cli": BASE | {"model", "solvers", "problem", "api", "store", "study", "report"},
}
"""Which top-level parts of sbtv each part may import (besides itself)."""


def _part(module: Path) -> str:
    rel = module.relative_to(ROOT)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported sbtv part) of every import of ``path``; ``from sbtv import
    __version__`` counts as the base layer, any other use of the facade ``sbtv`` as
    ``api`` (its attributes are the API's functions)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "sbtv":
                    out.append((node.lineno, parts[1] if len(parts) > 1 else "api"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            if parts[0] != "sbtv":
                continue
            if len(parts) > 1:
                out.append((node.lineno, parts[1]))
            else:
                for a in node.names:
                    out.append((node.lineno, "errors" if a.name == "__version__" else (
                        a.name if a.name in ALLOWED else "api")))
    return out


MODULES = sorted(p for p in ROOT.rglob("*.py") if p.name != "__init__.py" or p.parent != ROOT)


def test_every_part_has_a_rule():
    assert {_part(m) for m in MODULES} <= set(ALLOWED)


@pytest.mark.parametrize("module", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(module):
    part = _part(module)
    bad = [(line, target) for line, target in _imports(module)
           if target != part and target not in ALLOWED[part]]
    assert not bad, f"{module.relative_to(ROOT)} ({part}) imports upper or sideways layers: {bad}"


def test_the_rule_catches_an_upward_import(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("def f():\n    from sbtv.study.runner import run_study\n    import sbtv\n")
    assert [t for _, t in _imports(bad)] == ["study", "api"]


@pytest.mark.parametrize("package, forbidden", [
    ("sbtv.report", ("sbtv.problem", "sbtv.model", "sbtv.solvers", "sbtv.study", "casadi")),
    ("sbtv.store", ("sbtv.problem", "sbtv.model", "sbtv.solvers", "sbtv.study", "casadi")),
    ("sbtv.model", ("sbtv.problem", "sbtv.solvers", "sbtv.study", "sbtv.store")),
    ("sbtv.solvers", ("sbtv.problem", "sbtv.model", "sbtv.study", "sbtv.store")),
    ("sbtv.cli", ("casadi",)),
])
def test_importing_a_package_loads_no_upper_layer(package, forbidden):
    import subprocess
    import sys

    code = (f"import sys, {package}; "
            f"print(sorted(m for m in sys.modules if m.startswith({forbidden!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]", f"importing {package} loaded {out}"


def test_the_cli_offers_exactly_the_slip_presets_of_the_problem():
    """The CLI keeps its own tuple of preset names (building its parser must not import
    CasADi); it has to equal the problem's presets."""
    from sbtv.cli.args import SLIP_PRESET_NAMES
    from sbtv.problem.qss import SLIP_PRESETS

    assert tuple(SLIP_PRESETS) == SLIP_PRESET_NAMES


def _module_name(path: Path) -> str:
    parts = list(path.with_suffix("").relative_to(ROOT.parent).parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_imports(path: Path, modules: set[str], name: str) -> set[str]:
    """The sbtv modules ``path`` imports when it runs: at module level or inside a function,
    ``from a.b import c`` counting a.b.c where that is a module; imports under ``if
    TYPE_CHECKING:`` run only for the type checker and are left out."""
    tree = ast.parse(path.read_text(), str(path))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for name in (node.module, *(f"{node.module}.{a.name}" for a in node.names)):
                if name in modules:
                    out.add(name)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in modules)
    return out - {name}


def _import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_circle_inside_a_package():
    """No module of sbtv imports, directly or through others, a module that imports it back
    (function-level imports included: a lazy import hides a circle, it does not open it)."""
    modules = {_module_name(p) for p in ROOT.rglob("*.py")}
    graph = {_module_name(p): _runtime_imports(p, modules, _module_name(p))
             for p in ROOT.rglob("*.py")}
    assert _import_cycles(graph) == []


def test_the_circle_rule_catches_a_lazy_circle(tmp_path):
    graph = {"sbtv.a": {"sbtv.b"}, "sbtv.b": {"sbtv.c"}, "sbtv.c": {"sbtv.a"}, "sbtv.d": set()}
    assert _import_cycles(graph) == [["sbtv.a", "sbtv.b", "sbtv.c"]]
    lazy = tmp_path / "x.py"
    lazy.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import sbtv.y\n"
                    "def f():\n    from sbtv import z\n    from sbtv.w import v\n")
    assert _runtime_imports(lazy, {"sbtv.y", "sbtv.z", "sbtv.w", "sbtv.x"}, "sbtv.x") == {
        "sbtv.z", "sbtv.w"}
