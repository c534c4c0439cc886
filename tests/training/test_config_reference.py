"""The documented keys, defaults and flag defaults are those of the config tree."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from dexgrip.cli._common import CONFIG_FLAGS
from dexgrip.cli.main import build_parser
from dexgrip.training.config import PipelineConfig
from dexgrip.training.config_reference import key_table, rows, skill_default, write_key_table

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
FIX = (
    "docs/cli.md's table of config keys is out of date; rewrite it with: python -c "
    "'from dexgrip.training.config_reference import write_key_table; "
    'write_key_table("docs/cli.md")\''
)


def _default(table: str, key: str) -> object:
    """The tree's default of ``table.key`` (None where it is per skill)."""
    cfg = PipelineConfig()
    if table == "run":
        return getattr(cfg, key)
    if table == "skill":
        value = skill_default(key)
        return None if value == "per skill" else value
    return getattr(getattr(cfg, table), key)


def _shown(value: object) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    return str(value)


def test_the_docs_table_of_keys_is_generated_from_the_tree() -> None:
    assert key_table() in DOCS.read_text(encoding="utf-8"), FIX


def test_every_key_of_the_tree_is_in_the_table() -> None:
    keys = [k for k, *_ in rows()]
    cfg = PipelineConfig().layer()
    for table in ("run", "orient", "option"):
        names = cfg[table] if table != "option" else ("max_steps", "home_at_end")
        assert all(f"{table}.{k}" in keys for k in names)
    assert "orient.seed" not in keys  # it follows run.seed


def test_write_key_table_replaces_only_the_table(tmp_path: Path) -> None:
    doc = tmp_path / "cli.md"
    text = DOCS.read_text(encoding="utf-8")
    doc.write_text(text, encoding="utf-8")
    assert not write_key_table(doc)
    assert doc.read_text(encoding="utf-8") == text


def _run_flags() -> dict[str, argparse.Action]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest: a for a in sub.choices["run"]._actions}


@pytest.mark.parametrize("dest", sorted(CONFIG_FLAGS))
def test_each_config_flag_shows_the_default_of_the_tree(dest: str) -> None:
    table, key = CONFIG_FLAGS[dest]
    value = _default(table, key)
    help_text = _run_flags()[dest].help or ""
    if value is None:
        assert "tuned value" in help_text
    else:
        assert f"(default {_shown(value)}" in help_text, help_text


@pytest.mark.parametrize("dest", sorted(CONFIG_FLAGS))
def test_the_docs_flag_table_shows_the_default_of_the_tree(dest: str) -> None:
    table, key = CONFIG_FLAGS[dest]
    flag = "--" + dest.replace("_", "-")
    row = next(
        line for line in DOCS.read_text(encoding="utf-8").splitlines() if f"| `{flag} " in line
    )
    assert f"`{table}.{key}`" in row
    value = _default(table, key)
    if value is not None:
        assert re.search(rf"\({re.escape(_shown(value))}[;)]", row), row
