"""The table of config keys in ``docs/cli.md``, made from the config tree
(:mod:`dexgrip.training.config`), so that the documented keys and defaults cannot drift.

``tests/training/test_config_reference.py`` checks that the table in ``docs/cli.md`` is
:func:`key_table`; :func:`write_key_table` rewrites it there.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from dexgrip.constants import SKILLS
from dexgrip.training.config import (
    QUICK,
    RUN_KEYS,
    OptionOverrides,
    PipelineConfig,
    RandomizeSettings,
    skill_keys,
)
from dexgrip.training.hierarchical import OrientTrainingConfig
from dexgrip.training.skill_config import SkillTrainingConfig, default_config

__all__ = ["BEGIN", "END", "key_table", "write_key_table"]

BEGIN = "<!-- config keys: generated from dexgrip.training.config (config_reference) -->"
END = "<!-- end of config keys -->"
_ENTRY = re.compile(r"^ {8}(\w+): (.*)$")


def attribute_docs(cls: type) -> dict[str, str]:
    """The first sentence of each entry of a class docstring's ``Attributes:`` section."""
    doc = (cls.__doc__ or "").split("Attributes:", 1)
    out: dict[str, str] = {}
    name = ""
    for line in doc[1].splitlines() if len(doc) > 1 else []:
        m = _ENTRY.match(line)
        if m:
            name = m.group(1)
            out[name] = m.group(2).strip()
        elif name and line.startswith(" " * 12):
            out[name] += " " + line.strip()
    return {k: _first_sentence(v) for k, v in out.items()}


def _first_sentence(text: str) -> str:
    """The first sentence of a docstring entry, its reST roles as Markdown code."""
    head = re.split(r"(?<=[a-z0-9)`])\. ", text, maxsplit=1)[0].rstrip(".")
    head = re.sub(r":\w+:`~[\w.]*?(\w+)`", r"`\1`", head)
    head = re.sub(r":\w+:`([^`]+)`", r"`\1`", head)
    return head.replace("``", "`").replace("|", "\\|")


def _value(v: Any) -> str:
    """A default as a TOML value (a schedule as its JSON object)."""
    if v is None:
        return "unset"
    if hasattr(v, "to_dict"):
        v = v.to_dict()
    return f"`{json.dumps(v)}`"


def skill_default(key: str) -> Any:
    """The default of ``skill.KEY`` where every skill's tuned config has the same, else
    ``"per skill"``."""
    values = [getattr(default_config(s), key) for s in SKILLS]
    if all(v == values[0] for v in values):
        return values[0]
    return "per skill"


def rows() -> Iterator[tuple[str, str, str, str]]:
    """``(key, default, --quick, meaning)`` for every key of the tree."""
    cfg = PipelineConfig()
    run_doc = attribute_docs(PipelineConfig)
    for k in RUN_KEYS:
        yield f"run.{k}", _value(getattr(cfg, k)), _quick("run", k), run_doc[k]
    orient_doc = attribute_docs(OrientTrainingConfig)
    for f in fields(OrientTrainingConfig):
        if f.name != "seed":
            value = _value(getattr(cfg.orient, f.name))
            yield f"orient.{f.name}", value, _quick("orient", f.name), orient_doc[f.name]
    skill_doc = attribute_docs(SkillTrainingConfig)
    for k in skill_keys():
        default = skill_default(k)
        shown = default if default == "per skill" else _value(default)
        yield f"skill.{k}", shown, _quick("skill", k), skill_doc[k]
    option_doc = attribute_docs(OptionOverrides)
    for f in fields(OptionOverrides):
        yield f"option.{f.name}", "unset", "", option_doc[f.name]
    randomize_doc = attribute_docs(RandomizeSettings)
    for f in fields(RandomizeSettings):
        if f.default is not MISSING:
            value = _value(f.default)
            yield f"randomize.{f.name}", value, _quick("randomize", f.name), randomize_doc[f.name]
    yield "randomize.RANGE", "`PhysicsRanges`", "", randomize_doc["ranges"]


def _quick(table: str, key: str) -> str:
    value = QUICK.get(table, {}).get(key)
    return "" if value is None else _value(value)


def key_table() -> str:
    """The Markdown table of every key, its default and its ``--quick`` value."""
    lines = [
        BEGIN,
        "| key | default | `--quick` | meaning |",
        "| --- | --- | --- | --- |",
        *(f"| `{k}` | {d} | {q} | {m} |" for k, d, q, m in rows()),
        END,
    ]
    return "\n".join(lines)


def write_key_table(path: str | Path) -> bool:
    """Replace the table between :data:`BEGIN` and :data:`END` in ``path``; True if it
    changed."""
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    start, end = text.index(BEGIN), text.index(END) + len(END)
    new = text[:start] + key_table() + text[end:]
    p.write_text(new, encoding="utf-8")
    return new != text
