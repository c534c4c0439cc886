"""The learning-time table: our wall time per skill and for the high level, beside the paper's.

The paper learned the eight skills in about 9 h and the high level in about 1 h on the real
gripper. In simulation we report (a) our wall time on this machine and (b) the *simulated
gripper time* = low-level actions x the control period (0.2 s): how long the same experience
would take on hardware that runs as fast as the model (the real pneumatics are ~20x slower
than the paper's own simulation, so this is a lower bound).

``dexgrip reproduce timing [--run RUN]`` reads a run folder's ``summary.json`` (or runs the
main job first, ``--quick`` for a short one) and writes ``timing.csv``, ``timing.md`` and
``timing.json``; the last two also give the machine's speed that the run measured
(:mod:`dexgrip.training.machine_speed`), where it did.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from dexgrip.constants import CONTROL_PERIOD_S, SKILLS
from dexgrip.training.config import QUICK, merge, resolve
from dexgrip.training.pipeline import run_pipeline
from dexgrip.training.run_folder import (
    RunFolder,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    read_json,
)

__all__ = ["PAPER_HOURS", "run_timing", "timing_rows"]

#: The paper's learning times on the hardware, hours.
PAPER_HOURS = {"skills": 9.0, "high_level": 1.0}
COLUMNS = ("part", "wall_seconds", "env_steps", "gripper_seconds", "paper_hours")


def timing_rows(summary: dict[str, Any]) -> list[list[Any]]:
    """Rows of the table from a run's ``summary.json``."""
    t = summary["timing"]
    period = float(t.get("control_period_s", CONTROL_PERIOD_S))
    rows: list[list[Any]] = []
    skills = summary.get("skills") or {}
    for s in SKILLS:
        if s in skills:
            steps = int(skills[s]["env_steps"])
            rows.append([s, float(skills[s]["wall_seconds"]), steps, steps * period, ""])
    steps = int(t.get("skills_env_steps", 0))
    rows.append(
        [
            "8 skills (wall, parallel)",
            float(t.get("skills_wall_seconds", 0.0)),
            steps,
            steps * period,
            PAPER_HOURS["skills"],
        ]
    )
    hl = int(t.get("orient_env_steps", 0))
    rows.append(
        ["high level", float(t["orient_train_seconds"]), hl, hl * period, PAPER_HOURS["high_level"]]
    )
    return rows


def _markdown(rows: list[list[Any]], source: str, speed: dict[str, float] | None) -> str:
    lines = [
        f"Learning time (from `{source}`); gripper time = low-level actions x 0.2 s.",
        "",
        "| part | our wall time | low-level actions | simulated gripper time | paper (hardware) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for part, wall, steps, grip, paper in rows:
        p = f"{paper:g} h" if paper != "" else ""
        lines.append(f"| {part} | {wall:.0f} s | {steps} | {grip / 3600:.2f} h | {p} |")
    if speed:  # older runs did not probe the machine
        lines += [
            "",
            f"The machine ran {speed['start']:.0f} `mj_step` calls/s before the run and "
            f"{speed['end']:.0f} after it (`dexgrip.training.machine_speed`).",
        ]
    return "\n".join(lines) + "\n"


def run_timing(
    out_dir: str | os.PathLike[str],
    *,
    run: str | os.PathLike[str] | None = None,
    quick: bool = False,
    seed: int = 0,
    workers: int = 2,
    force: bool = False,
    quiet: bool = False,
) -> dict[str, Path]:
    """Write the table from ``run`` (a finished run folder) or from a fresh main job."""
    out = Path(out_dir)
    if run is None:
        RunFolder(out).prepare(force=force)
        layer = merge(QUICK, {}) if quick else {}
        layer = merge(layer, {"run": {"seed": seed, "workers": workers}})
        run = out / "run"
        run_pipeline(
            run,
            resolve(layer, source="timing"),
            force=True,
            quiet=quiet,
            command="dexgrip reproduce timing",
        )
    else:
        out.mkdir(parents=True, exist_ok=True)
    summary = read_json(Path(run) / "summary.json", "run summary")
    rows = timing_rows(summary)
    speed = summary["timing"].get("physics_steps_per_second")
    csv_path = atomic_write_csv(out / "timing.csv", COLUMNS, rows)
    md_path = atomic_write_text(out / "timing.md", _markdown(rows, str(run), speed))
    json_path = atomic_write_json(
        out / "timing.json",
        {
            "run": str(run),
            "rows": [dict(zip(COLUMNS, r, strict=True)) for r in rows],
            "physics_steps_per_second": speed,
        },
    )
    return {"csv": csv_path, "md": md_path, "json": json_path}
