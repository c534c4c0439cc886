"""Imports point down: training never imports experiments or cli; experiments never cli."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "dexgrip"
RULES = {
    "training/pipeline.py": ("dexgrip.cli", "dexgrip.experiments"),
    "training/run_folder.py": ("dexgrip.cli", "dexgrip.experiments", "dexgrip.hierarchy"),
    "training/config.py": ("dexgrip.cli", "dexgrip.experiments"),
    "training/datasets.py": ("dexgrip.cli", "dexgrip.experiments", "dexgrip.hierarchy"),
    "training/recording.py": ("dexgrip.cli", "dexgrip.experiments"),
    "training/demonstrations.py": ("dexgrip.cli", "dexgrip.experiments"),
    "experiments/fig7.py": ("dexgrip.cli",),
    "experiments/timing.py": ("dexgrip.cli",),
}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("module", sorted(RULES))
def test_imports_point_down(module: str) -> None:
    bad = [n for n in _imports(SRC / module) if n.startswith(RULES[module])]
    assert not bad, f"{module} imports {bad}"
