"""A run's learned skills in two Markdown tables: their training and evaluation, and how each
fared in qualification.

python tools/run_skills_table.py RUN

Reads ``RUN/skills/SKILL.json`` (online episodes, actions, wall time, the greedy evaluation
of the learned skill and of its gait on the same starts) and ``RUN/options/qualification.json``
(each stage of each skill: runs and drops charged to the option, tasks solved, median
low-level actions, the paired difference and the one-sided p-values; "randomised" after the
tasks marks a stage on drawn grippers).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexgrip.constants import SKILLS


def training_table(skills_dir: Path) -> list[str]:
    rows = [
        "| skill | online episodes | actions (demos + online) | wall s | success learned / gait "
        "| drops learned / gait | progress per action learned / gait |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for skill in SKILLS:
        path = skills_dir / f"{skill}.json"
        if not path.is_file():
            continue
        rec = json.loads(path.read_text())
        m, g = rec["metrics"], rec.get("gait_metrics") or {}

        def pair(key: str, fmt: str, m: dict = m, g: dict = g) -> str:
            return f"{m[key]:{fmt}} / {g[key]:{fmt}}" if key in g else f"{m[key]:{fmt}} / -"

        rows.append(
            f"| `{skill}` | {rec['episodes']} | {rec['env_steps']} | {rec['wall_seconds']:.0f} "
            f"| {pair('success_rate', '.0%')} | {pair('drop_rate', '.0%')} "
            f"| {pair('progress_per_action', '.2f')} {m.get('unit', '')} |"
        )
    return rows


def qualification_table(report: Path) -> list[str]:
    data = json.loads(report.read_text())
    rows = [
        "| skill | tasks | runs learned / gait | drops in them learned / gait | success learned / "
        "gait | median low-level learned / gait | paired difference | p learned worse (drops, "
        "actions, success) | kept | reason |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for skill, reason in data.get("screened_out", {}).items():
        rows.append(f"| `{skill}` | | | | | | | | no | screened out: {reason} |")
    for entry in data["skills"]:
        for i, st in enumerate(entry["stages"]):
            last = i == len(entry["stages"]) - 1
            kept = ("yes" if entry["kept_learned"] else "no") if last else ""
            world = "" if st.get("world", "nominal") == "nominal" else " randomised"
            rows.append(
                f"| `{entry['skill']}` | {st['tasks']}{world} "
                f"| {st['learned_runs']} / {st['hand_runs']} "
                f"| {st['learned_drops']} / {st['hand_drops']} "
                f"| {st['learned_success']:.1%} / {st['hand_success']:.1%} "
                f"| {st['learned_low_level']:g} / {st['hand_low_level']:g} "
                f"| {st['low_level_difference']:+g} "
                f"| {st['p_more_drops']:.2f}, {st['p_more_actions']:.2f}, "
                f"{st['p_less_success']:.2f} | {kept} | {entry['reason'] if last else ''} |"
            )
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    args = p.parse_args()
    print("\n".join(training_table(args.run / "skills")))
    report = args.run / "options" / "qualification.json"
    if report.is_file():
        print()
        print("\n".join(qualification_table(report)))


if __name__ == "__main__":
    main()
