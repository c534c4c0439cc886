"""Atomic file writes: a temporary file in the target folder, flushed, then ``os.replace``.

A crash (even ``kill -9``) leaves the old file or the new one, never half a file. Used by every
layer that writes (option manifests, run folders, skill metadata, figure CSVs). The reading
side of their versioned JSON files is :func:`read_format_json`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip._version import __version__

__all__ = [
    "atomic_write_bytes",
    "atomic_write_csv",
    "atomic_write_json",
    "atomic_write_text",
    "read_format_json",
]


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file + ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """UTF-8 text, atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def replace_marked(path: str | os.PathLike[str], begin: str, end: str, block: str) -> Path:
    """Replace the text from marker ``begin`` to marker ``end`` (both kept in ``block``) in a
    text file, atomically."""
    text = Path(path).read_text(encoding="utf-8")
    start, stop = text.index(begin), text.index(end) + len(end)
    return atomic_write_text(path, text[:start] + block + text[stop:])


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones and non-finite floats as None (JSON)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """JSON (numpy values converted, NaN/inf as ``null``), atomically."""
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=2, sort_keys=False) + "\n")


def atomic_write_csv(
    path: str | os.PathLike[str], columns: Sequence[str], rows: Iterable[Sequence[Any]]
) -> Path:
    """A CSV file with a header row, atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_csv_cell(v) for v in row])
    return atomic_write_text(path, buf.getvalue())


def _csv_cell(v: Any) -> Any:
    if isinstance(v, bool | np.bool_):
        return int(v)
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return v


def read_format_json(
    path: Path,
    *,
    fmt: str,
    version: int | tuple[int, ...],
    what: str,
    error: type[Exception],
    fix: str = "",
) -> dict[str, Any]:
    """A JSON object whose ``format`` is ``fmt`` and ``format_version`` is ``version`` (or one
    of the versions given).

    Anything else raises ``error`` with one line naming ``path`` and ``what`` it should be
    (``fix``, e.g. ``"; delete it"``, is appended).
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path}: corrupt {what} ({exc}){fix}") from exc
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise error(f"{path}: not a dexgrip {what}{fix}")
    versions = version if isinstance(version, tuple) else (version,)
    if data.get("format_version") not in versions:
        readable = " or ".join(str(v) for v in versions)
        raise error(
            f"{path}: {what} format version {data.get('format_version')!r}, but this dexgrip "
            f"({__version__}) reads version {readable}{fix}"
        )
    return data
