"""Imports point down through the layers (``docs/architecture.md``), function-level ones too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "dexgrip"
#: Each layer and the packages above it, which it must never import.
FORBIDDEN = {
    "backends": ("envs", "agents", "hierarchy", "training", "experiments", "cli"),
    "envs": ("agents", "hierarchy", "training", "experiments", "cli"),
    "agents": ("envs", "backends", "hierarchy", "training", "experiments", "cli"),
    "hierarchy": ("training", "experiments", "cli"),
    "training": ("experiments", "cli"),
    "experiments": ("cli",),
}

#: Modules with narrower rules than their layer's: the packages each must not import.
NARROWER = {
    "training/run_folder.py": ("dexgrip.hierarchy",),
    "training/datasets.py": ("dexgrip.hierarchy",),
}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


MODULES = sorted(
    str(p.relative_to(SRC)) for layer in FORBIDDEN for p in (SRC / layer).rglob("*.py")
)


@pytest.mark.parametrize("module", MODULES)
def test_a_module_imports_no_layer_above_its_own(module: str) -> None:
    above = tuple(f"dexgrip.{name}" for name in FORBIDDEN[module.split("/")[0]])
    bad = sorted(n for n in _imports(SRC / module) if n.startswith(above))
    assert not bad, f"{module} imports {bad}, a layer above its own"


@pytest.mark.parametrize("module", sorted(NARROWER))
def test_narrower_rules(module: str) -> None:
    bad = sorted(n for n in _imports(SRC / module) if n.startswith(NARROWER[module]))
    assert not bad, f"{module} imports {bad}"


def test_every_layer_has_modules() -> None:
    for layer in FORBIDDEN:
        assert any(m.startswith(f"{layer}/") for m in MODULES), layer
