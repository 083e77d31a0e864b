"""The package's shape: its public names, its import layers, its lazy imports.

The layers, lowest first (``LAYERS``): a module imports only from layers below
its own, or from its own layer where ``ALLOWED`` says so, and the import graph
has no cycle. Every import counts: at module level, inside functions (the lazy
ones) and under ``TYPE_CHECKING``. Within the layers, the contact law is plain
numpy and knows nothing of Pinocchio; controllers sense the robot through its
kinematics and never read the simulator's ground state; the simulator is the
one place where dynamics, contact and control meet; matplotlib and meshcat are
imported only inside the functions that draw.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import hopperpin

PACKAGE = Path(hopperpin.__file__).parent

#: The layers, lowest first. ``files`` and ``exceptions`` are the foundations every
#: layer may use; ``control.*`` and ``viz.*`` count as ``control`` and ``viz``.
LAYERS: list[tuple[str, set[str]]] = [
    ("foundations", {"exceptions", "files", "memory", "outputs"}),
    ("params", {"params"}),
    ("model", {"model"}),
    ("dynamics | contact | terrain | zmp", {"dynamics", "contact", "terrain", "zmp"}),
    ("control", {"control"}),
    (
        "engine",
        {
            "results",
            "hops",
            "derived",
            "integrators",
            "pushes",
            "recording",
            "reference",
            "engine",
            "sim",
            "batch",
            "scenarios",
            "config",
        },
    ),
    (
        "analysis",
        {"metrics", "stability", "gait", "sweep_spec", "sweep_table", "sweep"} | {"robustness"},
    ),
    ("plots | viz", {"plots", "viz", "mjcf", "sweep_plots", "robustness_plots"}),
    ("envs", {"envs"}),
    ("cli", {"cli"}),
]
LAYER_OF = {module: rank for rank, (_, modules) in enumerate(LAYERS) for module in modules}

#: module -> the hopperpin modules it may import. Finer than the layers: an edge
#: within a layer is allowed only here (the 3-D view follows the figures' colours,
#: so viz reads them from plots, never the other way round).
ALLOWED: dict[str, set[str]] = {
    "exceptions": set(),
    "files": set(),
    "params": {"exceptions"},
    "model": {"exceptions", "files"},
    "dynamics": {"exceptions", "model"},
    "contact": {"params"},
    "terrain": {"params"},
    "memory": {"exceptions"},
    "outputs": {"files"},
    "control": {"control", "dynamics", "model", "params", "exceptions", "terrain"},
    "results": {"exceptions", "files", "hops", "model", "params"},
    "hops": {"control", "model", "zmp"},
    "derived": {"control", "model", "params", "zmp"},
    "integrators": {"contact", "control", "pushes", "terrain"},
    "pushes": {"control", "params"},
    "recording": {"control", "derived", "exceptions", "model", "params", "results"},
    "reference": {"contact", "control", "hops", "integrators", "model", "params", "recording"}
    | {"pushes", "terrain"},
    "engine": {"control", "exceptions", "hops", "model", "params", "recording", "terrain"},
    "sim": {"control", "engine", "exceptions", "model", "params", "recording", "reference"}
    | {"results"},
    "batch": {"control", "engine", "exceptions", "model", "params", "recording", "reference"}
    | {"results", "sim"},
    "scenarios": {"control", "exceptions", "model", "params", "results", "sim"},
    "config": {"exceptions", "files", "model", "params", "scenarios"},
    "mjcf": {"exceptions", "model", "params", "results"},
    "zmp": set(),
    "metrics": {"control", "hops", "results", "zmp"},
    "stability": {"exceptions"},
    "gait": {"control", "engine", "exceptions", "model", "recording", "scenarios", "stability"},
    "sweep_spec": {"config", "exceptions", "params", "scenarios"},
    "sweep_table": {"exceptions", "files", "metrics", "results", "scenarios"},
    "sweep": {"batch", "exceptions", "files", "gait", "model", "scenarios"}
    | {"sweep_spec", "sweep_table"},
    "sweep_plots": {"exceptions", "plots", "sweep"},
    "robustness": {"exceptions", "sweep"},
    "robustness_plots": {"robustness", "sweep"},
    "plots": {"control", "exceptions", "files", "model", "results", "terrain", "zmp"},
    "viz": {"viz", "exceptions", "files", "model", "results", "plots", "terrain"},
    "envs": {
        "envs",
        "config",
        "control",
        "engine",
        "exceptions",
        "model",
        "params",
        "recording",
        "results",
        "scenarios",
        "terrain",
        "viz",
    },
    "cli": {
        "cli",
        "config",
        "exceptions",
        "files",
        "gait",
        "memory",
        "metrics",
        "mjcf",
        "model",
        "outputs",
        "params",
        "plots",
        "results",
        "scenarios",
        "sweep",
        "sweep_plots",
        "sweep_spec",
        "sweep_table",
        "viz",
    },
}

#: Imports that go up the layers, each with its reason, so that none can be added unseen
#: (there are none: a module imports only from the layers below its own).
UPWARD: dict[tuple[str, str], str] = {}
HEAVY = ("matplotlib", "meshcat", "mujoco", "gymnasium")
#: A heavy package a module may import when it is imported: Gymnasium in the environments'
#: package, which exists to register with it (nothing else in hopperpin imports that).
HEAVY_HOME = {"gymnasium": "envs"}

#: Within the viz package, module -> the viz modules it may import: the scene knows
#: nothing of the HTML export or the live server.
VIZ_ALLOWED: dict[str, set[str]] = {
    "__init__": {"scene", "html", "server"},
    "framing": {"ground"},
    "ground": set(),
    "scene": {"framing", "ground"},
    "html": {"scene"},
    "server": {"scene", "html"},
}


def _module_name(path: Path) -> str:
    """The layer-table name of a package file (the sub-package for control/ and viz/)."""
    return path.relative_to(PACKAGE).with_suffix("").parts[0]


def _dotted(path: Path) -> list[str]:
    """The module's dotted name below hopperpin, as parts (``__init__`` dropped)."""
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


class _ImportReader(ast.NodeVisitor):
    """Every import statement of a module, and whether it runs when the module is imported."""

    def __init__(self) -> None:
        self.found: list[tuple[ast.Import | ast.ImportFrom, bool]] = []
        self._deferred = 0

    def _defer(self, node: ast.AST) -> None:
        self._deferred += 1
        self.generic_visit(node)
        self._deferred -= 1

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._defer(node)

    def visit_AsyncFunctionDef(self, node: ast.AsyncFunctionDef) -> None:
        self._defer(node)

    def visit_Lambda(self, node: ast.Lambda) -> None:
        self._defer(node)

    def visit_If(self, node: ast.If) -> None:
        if not _is_type_checking(node.test):
            self.generic_visit(node)
            return
        self._deferred += 1
        for child in node.body:
            self.visit(child)
        self._deferred -= 1
        for child in node.orelse:
            self.visit(child)

    def visit_Import(self, node: ast.Import) -> None:
        self.found.append((node, self._deferred == 0))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        self.found.append((node, self._deferred == 0))


def _imports(path: Path, source: str | None = None) -> tuple[set[tuple[str, ...]], set[str]]:
    """(hopperpin modules imported, as dotted parts below hopperpin; third-party roots
    imported when the module is imported).

    Every import statement of the file counts for the first: at module level, inside
    functions and classes, and under ``if TYPE_CHECKING``. The second holds those that
    run on import (not inside a function, not under ``TYPE_CHECKING``).
    """
    text = path.read_text(encoding="utf-8") if source is None else source
    reader = _ImportReader()
    reader.visit(ast.parse(text))
    package = _dotted(path) if path.name == "__init__.py" else _dotted(path)[:-1]
    internal: set[tuple[str, ...]] = set()
    external: set[str] = set()
    for node, on_import in reader.found:
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "hopperpin":
                    internal.add(tuple(parts[1:]))
                elif on_import:
                    external.add(parts[0])
            continue
        if node.level == 0:
            parts = (node.module or "").split(".")
            if parts[0] != "hopperpin":
                if on_import:
                    external.add(parts[0])
                continue
            base = parts[1:]
        else:
            up = node.level - 1
            base = package[: len(package) - up] + (node.module.split(".") if node.module else [])
        if node.module is None or not base:
            # ``from . import x``: x is a module of that package, or a name of its __init__.
            for alias in node.names:
                candidate = PACKAGE.joinpath(*base, alias.name)
                is_module = candidate.with_suffix(".py").is_file() or candidate.is_dir()
                internal.add((*base, alias.name) if is_module else tuple(base))
        else:
            internal.add(tuple(base))
    return {p for p in internal if p}, external


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        if name in ("__init__", "__main__"):
            continue
        yield name, path


def _graph() -> dict[str, set[str]]:
    """module -> the hopperpin modules it imports (layer-table names), over the package."""
    graph: dict[str, set[str]] = {}
    for name, path in _modules():
        internal, _ = _imports(path)
        graph.setdefault(name, set()).update(p[0] for p in internal)
    for name in graph:
        graph[name].discard(name)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


@pytest.mark.parametrize(("name", "path"), list(_modules()), ids=lambda x: str(x))
def test_layers(name: str, path: Path) -> None:
    internal, external = _imports(path)
    assert name in ALLOWED, f"{path}: add it to the layer table"
    extra = {p[0] for p in internal} - ALLOWED[name] - {name}
    assert not extra, f"{path} imports {sorted(extra)}, outside its layer"
    heavy = {m for m in external & set(HEAVY) if HEAVY_HOME.get(m) != name}
    assert not heavy, f"{path} imports {sorted(heavy)} at module level; import it lazily"


def test_the_layer_table_goes_down_the_layers() -> None:
    assert set(ALLOWED) <= set(LAYER_OF), set(ALLOWED) - set(LAYER_OF)
    for module, allowed in ALLOWED.items():
        for other in allowed - {module}:
            if (module, other) in UPWARD:
                assert LAYER_OF[other] > LAYER_OF[module], f"{module} -> {other} is not upward"
                continue
            assert LAYER_OF[other] <= LAYER_OF[module], (
                f"{module} ({LAYERS[LAYER_OF[module]][0]}) may not import "
                f"{other} ({LAYERS[LAYER_OF[other]][0]})"
            )


def test_upward_imports_are_the_listed_ones_and_still_there() -> None:
    graph = _graph()
    upward = {(a, b) for a, targets in graph.items() for b in targets if LAYER_OF[b] > LAYER_OF[a]}
    assert upward == set(UPWARD), (
        f"new upward imports: {sorted(upward - set(UPWARD))}; "
        f"gone (remove them from UPWARD): {sorted(set(UPWARD) - upward)}"
    )


def test_no_import_cycle_but_through_the_listed_upward_imports() -> None:
    graph = _graph()
    for a, b in UPWARD:
        graph[a].discard(b)
    assert _cycle(graph) is None, f"import cycle: {' -> '.join(_cycle(graph) or [])}"


def test_cycle_detector() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_imports_inside_functions_and_type_checking_blocks_are_read() -> None:
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from .results import SimResult\n    import numpy\n"
        "def f():\n    from .plots import fig6\n    import hopperpin.viz.scene\n"
        "    import matplotlib\n"
        "class C:\n    import json\n    def g(self):\n        from . import metrics\n"
        "    h = lambda: __import__('x')\n"
    )
    internal, external = _imports(PACKAGE / "probe.py", source)
    assert internal == {("results",), ("plots",), ("viz", "scene"), ("metrics",)}
    assert external == {"typing", "json"}  # matplotlib only inside f, numpy for type checking
    nested, _ = _imports(
        PACKAGE / "control" / "probe.py", "from ..params import X\nfrom . import base\n"
    )
    assert nested == {("params",), ("control", "base")}


def test_viz_modules_keep_their_order() -> None:
    paths = sorted((PACKAGE / "viz").glob("*.py"))
    assert {p.stem for p in paths} == set(VIZ_ALLOWED)
    for path in paths:
        internal, _ = _imports(path)
        inside = {p[1] for p in internal if p[0] == "viz" and len(p) > 1}
        extra = inside - VIZ_ALLOWED[path.stem]
        assert not extra, f"{path} imports viz.{sorted(extra)}"


def test_contact_law_knows_nothing_of_pinocchio() -> None:
    _, external = _imports(PACKAGE / "contact.py")
    assert "pinocchio" not in external


def test_every_exported_name_resolves() -> None:
    """(ruff RUF022 keeps __all__ sorted.)"""
    for name in hopperpin.__all__:
        assert hasattr(hopperpin, name), name


def test_importing_the_package_and_cli_pulls_no_heavy_dependency() -> None:
    code = (
        "import sys, hopperpin, hopperpin.cli, hopperpin.plots, hopperpin.viz;"
        f"print([m for m in {HEAVY!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
