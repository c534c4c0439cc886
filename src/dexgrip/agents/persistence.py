"""Agent files: ``.npz`` arrays (``allow_pickle=False``) plus JSON metadata, written atomically.

Layout of a file: every array under its own name, plus ``__metadata__``, a ``uint8`` array that
holds UTF-8 JSON::

    {"format": "dexgrip.agent", "format_version": 1, "algorithm": "SarsaLambda",
     "dexgrip_version": "0.1.0", "hyperparameters": {...}, "observation_space": {...},
     "action_space": {...}, "state": {...}}

Writes go to a temporary file in the target folder, are flushed to disk and then moved over the
target with ``os.replace``, so a reader never sees half a file. Pickles are never loaded. Every
problem with a file raises an :class:`AgentFileError` (a ``ValueError``) that names the file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip._version import __version__

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "AgentFileError",
    "FormatVersionError",
    "SpaceMismatchError",
    "check_spaces",
    "read_agent_file",
    "write_agent_file",
]

FORMAT = "dexgrip.agent"
FORMAT_VERSION = 1
_META_KEY = "__metadata__"
_REQUIRED = ("format", "format_version", "algorithm", "dexgrip_version")
#: The JSON type of each metadata entry (where present).
_META_TYPES: dict[str, type] = {
    "format_version": int,
    "algorithm": str,
    "dexgrip_version": str,
    "module": str,
    "hyperparameters": dict,
    "observation_space": dict,
    "action_space": dict,
    "state": dict,
    "labels": dict,
}
_JSON_NAMES = {dict: "an object", str: "a string", int: "an integer"}


class AgentFileError(ValueError):
    """An agent file is missing, truncated, corrupt or not an agent file."""


class FormatVersionError(AgentFileError):
    """An agent file was written in another format version."""


class SpaceMismatchError(AgentFileError):
    """An agent file was made for other observation or action spaces."""


def write_agent_file(
    path: str | os.PathLike[str], arrays: dict[str, np.ndarray], metadata: dict[str, Any]
) -> Path:
    """Write ``arrays`` and ``metadata`` atomically to ``path``; returns the path.

    ``format``, ``format_version`` and ``dexgrip_version`` are filled in; ``metadata`` must hold
    ``algorithm`` and be JSON-serialisable. Object arrays are refused.
    """
    path = Path(path)
    if "algorithm" not in metadata:
        raise ValueError("metadata needs an 'algorithm' entry")
    if _META_KEY in arrays:
        raise ValueError(f"array name {_META_KEY!r} is reserved")
    for name, arr in arrays.items():
        if np.asarray(arr).dtype.hasobject:
            raise TypeError(f"array {name!r} has dtype object; agent files hold plain numbers")
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "dexgrip_version": __version__,
        **metadata,
    }
    blob = np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            payload: dict[str, Any] = {_META_KEY: blob, **arrays}
            np.savez(fh, **payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_agent_file(
    path: str | os.PathLike[str], *, algorithm: str | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read an agent file; returns ``(arrays, metadata)``.

    Raises :class:`FormatVersionError` for another format version, :class:`AgentFileError` for a
    missing, truncated, corrupt or foreign file (metadata entries of the wrong JSON type, NaN or
    infinite values in a float array), or when ``algorithm`` is given and differs.
    """
    path = Path(path)
    if not path.is_file():
        raise AgentFileError(f"{path}: no such agent file")
    try:
        with open(path, "rb") as fh:
            magic = fh.read(6)
        if not magic.startswith(b"PK\x03\x04"):  # numpy would guess a pickle, suggest loading it
            what = "a single .npy array" if magic == b"\x93NUMPY" else "not an .npz archive"
            raise AgentFileError(
                f"{path}: not a dexgrip agent file ({what}); give a file an agent's save() wrote"
            )
        data = np.load(path, allow_pickle=False)
        with data:
            if _META_KEY not in data.files:
                raise AgentFileError(f"{path}: not a dexgrip agent file (no {_META_KEY})")
            arrays = {k: data[k] for k in data.files}
    except AgentFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        if isinstance(exc, ValueError) and "allow_pickle" in str(exc):
            raise AgentFileError(
                f"{path}: holds object (pickled) arrays, which dexgrip never loads; not a file "
                "an agent's save() wrote"
            ) from exc
        raise AgentFileError(f"{path}: truncated or corrupt agent file ({exc})") from exc
    blob = arrays.pop(_META_KEY)
    try:
        meta = json.loads(blob.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise AgentFileError(f"{path}: corrupt metadata ({exc})") from exc
    if not isinstance(meta, dict):
        raise AgentFileError(
            f"{path}: not a dexgrip agent file (its metadata is a JSON {type(meta).__name__}, "
            "not an object)"
        )
    if meta.get("format") != FORMAT:
        raise AgentFileError(f"{path}: not a dexgrip agent file (format {meta.get('format')!r})")
    missing = [k for k in _REQUIRED if k not in meta]
    if missing:
        raise AgentFileError(f"{path}: metadata lacks {missing}")
    for key, want in _META_TYPES.items():
        value = meta.get(key)
        if key in meta and (not isinstance(value, want) or isinstance(value, bool)):
            raise AgentFileError(
                f"{path}: corrupt metadata: {key!r} is {value!r}, not {_JSON_NAMES[want]}; "
                "give a file an agent's save() wrote"
            )
    for name, arr in arrays.items():
        if arr.dtype.kind in "fc" and not np.isfinite(arr).all():
            bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
            raise AgentFileError(
                f"{path}: array {name!r} holds {bad} of {arr.size} values that are NaN or "
                "infinite; the agent diverged or the file is corrupt: retrain it"
            )
    if meta["format_version"] != FORMAT_VERSION:
        raise FormatVersionError(
            f"{path}: agent file format version {meta['format_version']!r}, but this dexgrip "
            f"({__version__}) reads format version {FORMAT_VERSION}"
        )
    if algorithm is not None and meta["algorithm"] != algorithm:
        raise AgentFileError(
            f"{path}: file holds a {meta['algorithm']} agent, not a {algorithm} agent"
        )
    return arrays, meta


def check_spaces(
    path: str | os.PathLike[str],
    metadata: dict[str, Any],
    observation: dict[str, Any] | None,
    action: dict[str, Any] | None,
) -> None:
    """``SpaceMismatchError`` if the file's spaces differ from the given space descriptions."""
    for key, want in (("observation_space", observation), ("action_space", action)):
        if want is not None and metadata.get(key) != want:
            raise SpaceMismatchError(
                f"{path}: agent was made for {key} {metadata.get(key)}, not {want}"
            )
