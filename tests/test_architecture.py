"""The package's shape: its public names, its import layers, its lazy imports.

The layers (a module may import those listed for it, and nothing above it):
the contact law is plain numpy and knows nothing of Pinocchio; controllers
sense the robot through its kinematics and never read the simulator's ground
state; the simulator is the one place where dynamics, contact and control
meet; matplotlib and meshcat are imported only inside the functions that
draw.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import hopperpin

PACKAGE = Path(hopperpin.__file__).parent

#: module -> the hopperpin modules it may import (control.* counts as "control").
ALLOWED: dict[str, set[str]] = {
    "exceptions": set(),
    "params": {"exceptions"},
    "model": {"exceptions"},
    "dynamics": {"model"},
    "contact": {"params"},
    "zmp": set(),
    "memory": {"exceptions"},
    "outputs": set(),
    "results": {"exceptions"},
    "control": {"control", "dynamics", "model", "params", "exceptions"},
    "derived": {"model", "params", "zmp"},
    "metrics": {"results"},
    "sim": {"contact", "control", "exceptions", "model", "params", "results", "derived"},
    "batch": {"contact", "control", "exceptions", "model", "params", "results", "derived", "sim"},
    "scenarios": {"control", "exceptions", "model", "params", "results", "sim"},
    "config": {"exceptions", "model", "params", "scenarios"},
    "plots": {"exceptions", "model", "results", "metrics", "zmp", "control"},
    "viz": {"exceptions", "model", "results"},
    "mjcf": {"exceptions", "model", "params", "results"},
}
HEAVY = ("matplotlib", "meshcat", "mujoco")


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    return rel.parts[0]


def _internal_imports(path: Path) -> tuple[set[str], set[str]]:
    """(hopperpin modules imported, third-party roots imported at module level)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    internal: set[str] = set()
    external: set[str] = set()
    in_package = path.parent != PACKAGE
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                root = (node.module or "").split(".")[0]
                if root == "hopperpin":
                    internal.add((node.module or "").split(".")[1])
                else:
                    external.add(root)
            else:
                depth = node.level - (1 if in_package else 0)
                if depth == 0 and in_package:
                    internal.add("control")
                elif node.module:
                    internal.add(node.module.split(".")[0])
                else:
                    internal.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            external.update(alias.name.split(".")[0] for alias in node.names)
    return internal, external


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        if name in ("__init__", "__main__", "cli"):
            continue
        yield name, path


@pytest.mark.parametrize(("name", "path"), list(_modules()), ids=lambda x: str(x))
def test_layers(name: str, path: Path) -> None:
    internal, external = _internal_imports(path)
    assert name in ALLOWED, f"{path}: add it to the layer table"
    extra = internal - ALLOWED[name] - {name}
    assert not extra, f"{path} imports {sorted(extra)}, outside its layer"
    heavy = external & set(HEAVY)
    assert not heavy, f"{path} imports {sorted(heavy)} at module level; import it lazily"


def test_contact_law_knows_nothing_of_pinocchio() -> None:
    _, external = _internal_imports(PACKAGE / "contact.py")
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
