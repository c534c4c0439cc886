"""The robustness report's figure: each skill's speed and the task's true success per range."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from dexgrip._atomic import atomic_write_bytes


def plot_robustness(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Two panels over the conditions: skills' speed relative to nominal, task true success."""
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    skills = [s for s in dict.fromkeys(r["subject"] for r in rows) if s != "task"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    x = range(len(conditions))
    for skill in skills:
        speed = [_value(rows, c, skill, "relative_speed") for c in conditions]
        top.plot(x, speed, marker="o", label=skill)
    top.axhline(0.7, color="grey", linestyle="--", linewidth=1)
    top.set_ylabel("speed / nominal")
    top.legend(ncol=4, fontsize=8)
    true = [_value(rows, c, "task", "true_success_rate") for c in conditions]
    declared = [_value(rows, c, "task", "success_rate") for c in conditions]
    bottom.bar(x, true, color="tab:green", label="true success")
    bottom.plot(x, declared, "k_", markersize=14, label="declared")
    bottom.axhline(0.95, color="grey", linestyle="--", linewidth=1)
    bottom.set_ylabel("task success")
    bottom.set_ylim(0, 1.05)
    bottom.legend(fontsize=8)
    bottom.set_xticks(list(x), conditions, rotation=60, ha="right", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _value(rows: Sequence[dict[str, Any]], condition: str, subject: str, key: str) -> float:
    for r in rows:
        if r["condition"] == condition and r["subject"] == subject:
            v = r[key]
            return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else math.nan
    return math.nan
