"""Imports point down through the layers of ``docs/architecture.md``, function-level ones too.

The layer order lives in :data:`ORDER` (top to bottom; a tuple of names is one level of
siblings, which do not import each other); :data:`NARROWER` adds the few rules a plain order
cannot say. A module may import its own layer, every layer below its own and the core modules
(``dexgrip/*.py``), nothing else. ``test_the_doc_states_the_same_layers`` keeps the doc's diagram
and its table of allowed imports equal to what this test checks.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "dexgrip"
DOC = ROOT / "docs" / "architecture.md"

#: The layers, top to bottom (docs/architecture.md); a tuple is one level of siblings.
ORDER: tuple[str | tuple[str, ...], ...] = (
    "cli",
    "experiments",
    "training",
    "hierarchy",
    ("agents", "envs"),
    "backends",
)
#: Layers that must not import a layer even though it lies below theirs.
NARROWER_LAYERS = {"agents": ("backends",)}  # agents know Gymnasium spaces, not the gripper
#: Modules with narrower rules than their layer's: the packages each must not import.
NARROWER = {
    "training/run_folder.py": ("dexgrip.hierarchy",),
    "training/datasets.py": ("dexgrip.hierarchy",),
}


def _levels() -> list[tuple[str, ...]]:
    return [level if isinstance(level, tuple) else (level,) for level in ORDER]


LAYERS = tuple(name for level in _levels() for name in level)


def allowed_imports() -> dict[str, tuple[str, ...]]:
    """Layer -> the other layers it may import (all below its own, less :data:`NARROWER_LAYERS`)."""
    levels = _levels()
    out = {}
    for i, level in enumerate(levels):
        below = [name for lower in levels[i + 1 :] for name in lower]
        for layer in level:
            out[layer] = tuple(n for n in below if n not in NARROWER_LAYERS.get(layer, ()))
    return out


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, package: str | None = None) -> set[str]:
    """Every module ``path`` imports, at the top or inside functions, relative ones resolved
    against ``package`` (default: the package of ``path`` under ``src/dexgrip``)."""
    if package is None:
        name = _module_name(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    parts = package.split(".")
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = parts[: len(parts) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            if node.module:
                names.add(module)
            else:  # from . import x: each x is a module or a name of the package
                names.update(f"{module}.{a.name}" for a in node.names)
    return names


def _layer_of(name: str) -> str | None:
    """The layer of a ``dexgrip`` module name; None for the core modules and foreign ones."""
    parts = name.split(".")
    if parts[0] != "dexgrip" or len(parts) < 2 or parts[1] not in LAYERS:
        return None
    return parts[1]


MODULES = sorted(str(p.relative_to(SRC)) for layer in LAYERS for p in (SRC / layer).rglob("*.py"))
CORE = sorted(p.name for p in SRC.glob("*.py"))


@pytest.mark.parametrize("module", MODULES)
def test_a_module_imports_only_its_own_layer_and_those_below(module: str) -> None:
    layer = module.split("/")[0]
    ok = {layer, *allowed_imports()[layer]}
    bad = sorted(n for n in _imports(SRC / module) if _layer_of(n) not in (None, *ok))
    assert not bad, f"{module} ({layer}) imports {bad}: not its own layer nor one below it"


@pytest.mark.parametrize("module", CORE)
def test_core_modules_import_no_layer(module: str) -> None:
    bad = sorted(n for n in _imports(SRC / module) if _layer_of(n) is not None)
    assert not bad, f"dexgrip/{module} imports {bad}; the core modules sit below every layer"


@pytest.mark.parametrize("module", sorted(NARROWER))
def test_narrower_rules(module: str) -> None:
    assert (SRC / module).is_file(), f"NARROWER names {module}, which is not in the repo"
    bad = sorted(n for n in _imports(SRC / module) if n.startswith(NARROWER[module]))
    assert not bad, f"{module} imports {bad}"


def test_every_package_is_a_layer_and_every_layer_has_modules() -> None:
    packages = {p.parent.name for p in SRC.glob("*/__init__.py")}
    assert packages == set(LAYERS), "a package of src/dexgrip is missing from ORDER (or gone)"
    for layer in LAYERS:
        assert any(m.startswith(f"{layer}/") for m in MODULES), layer


def test_the_scanner_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import numpy\n"
        "def f():\n"
        "    from dexgrip.cli import main\n"
        "    from . import base\n"
        "    from ..envs import skill_env\n",
        encoding="utf-8",
    )
    assert _imports(probe, package="dexgrip.agents") == {
        "numpy",
        "dexgrip.cli",
        "dexgrip.agents.base",
        "dexgrip.envs",
    }
    assert _module_name(SRC / "agents" / "base.py") == "dexgrip.agents.base"
    assert _module_name(SRC / "agents" / "__init__.py") == "dexgrip.agents"


def _doc_code_block() -> list[str]:
    text = DOC.read_text(encoding="utf-8")
    block = text.split("```", 2)[1]
    return [ln for ln in block.splitlines()[1:] if ln.strip()]


def test_the_doc_states_the_same_layers() -> None:
    """docs/architecture.md: the diagram lists ORDER's layers in order, and its table of
    allowed imports is :func:`allowed_imports`."""
    listed = [ln.split()[0] for ln in _doc_code_block()]
    assert [n for n in listed if n in LAYERS] == list(LAYERS), listed
    assert set(listed) - set(LAYERS) <= {"core", "models/"}, listed

    text = DOC.read_text(encoding="utf-8")
    rows = re.findall(r"^\| `(\w+)` \| (.*?) \|$", text, flags=re.MULTILINE)
    table = {layer: tuple(re.findall(r"`(\w+)`", cell)) for layer, cell in rows}
    assert table == allowed_imports()
