"""The training layer reads as functions a reader can hold in mind: none much over 60 lines."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TRAINING = Path(__file__).resolve().parents[1] / "src" / "dexgrip" / "training"
#: "Much over 60": a function of the training layer may run to this many lines, docstring in.
MAX_FUNCTION_LINES = 70


def long_functions(source: str, limit: int) -> list[tuple[str, int, int]]:
    """(name, first line, length) of every function or method in ``source`` over ``limit``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > limit:
                found.append((node.name, node.lineno, length))
    return found


def test_the_scanner_finds_a_long_function_and_a_long_method() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(5))
    method_body = "\n".join(f"    {line}" for line in body.splitlines())
    source = f"def f():\n{body}\n\nclass A:\n    def m(self):\n{method_body}\n"
    assert [(name, length) for name, _, length in long_functions(source, 4)] == [
        ("f", 6),
        ("m", 6),
    ]
    assert long_functions(source, 6) == []


@pytest.mark.parametrize("path", sorted(TRAINING.glob("*.py")), ids=lambda p: p.name)
def test_training_functions_are_short(path: Path) -> None:
    long = long_functions(path.read_text(encoding="utf-8"), MAX_FUNCTION_LINES)
    where = [f"{path.name}:{line} {name} ({n} lines)" for name, line, n in long]
    assert not where, f"split these functions (at most {MAX_FUNCTION_LINES} lines): {where}"
