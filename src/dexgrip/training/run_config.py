"""The config of a run folder: ``config.toml`` (a layer to rerun), ``config.json`` (the layer
and everything it resolved to), and what a resume compares with today's defaults."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dexgrip._atomic import jsonable
from dexgrip.training.config import ConfigError, PipelineConfig, dump_toml, resolve
from dexgrip.training.run_folder import (
    RunFolder,
    RunFolderError,
    atomic_write_json,
    atomic_write_text,
    read_json,
)

__all__ = ["changed_defaults", "load_run_config", "write_run_config"]

CONFIG_HEADER = "dexgrip run config (resolved); rerun with: dexgrip run --config THIS_FILE"


def write_run_config(
    folder: RunFolder, cfg: PipelineConfig, resolved: dict[str, Any] | None = None
) -> None:
    """``config.toml`` (re-runnable layer) and ``config.json`` (layer + everything resolved;
    ``resolved``: ``cfg.to_dict()`` if the caller has it already)."""
    layer = cfg.layer()
    atomic_write_text(folder.path / "config.toml", dump_toml(layer, CONFIG_HEADER))
    resolved = cfg.to_dict() if resolved is None else resolved
    atomic_write_json(folder.path / "config.json", {"layer": layer, "resolved": resolved})


def load_run_config(path: str | os.PathLike[str]) -> PipelineConfig:
    """The config a run folder was made with (from its ``config.json``)."""
    data = read_json(Path(path) / "config.json", "run config")
    if not isinstance(data, dict) or not isinstance(data.get("layer"), dict):
        raise RunFolderError(f"{Path(path) / 'config.json'}: not a dexgrip run config")
    try:
        return resolve(data["layer"], source=str(Path(path) / "config.json"))
    except ConfigError as exc:
        raise RunFolderError(str(exc)) from exc


def changed_defaults(path: str | os.PathLike[str], cfg: PipelineConfig) -> list[str]:
    """Keys (``"orient.symmetry"``) whose value in ``cfg``, resolved today, differs from what
    the run in ``path`` resolved when it started (its ``config.json``): defaults that changed
    since, or keys that did not exist then. Empty for a folder without a resolved config.

    ``config.json`` holds the run, orient and per-skill training settings, the ``[option]``
    overrides and what each option resolves to (``resolved_options``: a gait's own settings
    and cycle, a learned option's defaults), so a change of any of these is seen; a folder
    made before ``resolved_options`` existed is refused for that key."""
    data = read_json(Path(path) / "config.json", "run config")
    stored = data.get("resolved") if isinstance(data, dict) else None
    if not isinstance(stored, dict):
        return []
    today = json.loads(json.dumps(jsonable(cfg.to_dict())))  # as atomic_write_json wrote it
    return sorted(_differences(stored, today))


def _differences(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, Mapping) and isinstance(y, Mapping):
            out += _differences(x, y, f"{prefix}{key}.")
        elif key not in a or key not in b or x != y:
            out.append(f"{prefix}{key}")
    return out
