"""The outputs of a run: curves (CSV), plots (PNG), ``summary.json``, and the summary table
beside the paper's numbers."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dexgrip.constants import CONTROL_PERIOD_S, SKILLS
from dexgrip.training.config import PipelineConfig
from dexgrip.training.hierarchical import OrientEpisodes, robust_after
from dexgrip.training.high_level import CHECK_COLUMNS, HighLevelResult, write_orient_csv
from dexgrip.training.run_folder import (
    RunFolder,
    atomic_write_csv,
    plot_high_level,
    plot_skill_curves,
    read_csv,
)
from dexgrip.training.skill_trainer import SKILL_COLUMNS

__all__ = [
    "CONTROL_PERIOD_S",
    "PAPER",
    "RESULT_KEYS",
    "SKILL_COLUMNS",
    "build_summary",
    "summary_table",
    "write_curves",
    "write_plots",
]

#: Episodes per point of the skills' learning curves in ``plots/skills.png``.
PLOT_BLOCK = 25


def write_curves(
    folder: RunFolder, high_level: HighLevelResult, skill_records: Mapping[str, Any]
) -> None:
    """``curves/``: the high level's training, evaluation and checks, and every skill's."""
    _, train, evaluation, checks, _ = high_level
    folder.curves_dir.mkdir(exist_ok=True)
    write_orient_csv(folder.curves_dir / "orient_train.csv", train)
    write_orient_csv(folder.curves_dir / "orient_eval.csv", evaluation)
    if checks:
        atomic_write_csv(folder.curves_dir / "orient_checks.csv", CHECK_COLUMNS, checks)
    if skill_records:
        atomic_write_csv(
            folder.curves_dir / "skills.csv",
            ("skill", *SKILL_COLUMNS),
            (
                [s, *row]
                for s in SKILLS
                for row in zip(*read_csv(folder.skills_dir / f"{s}.csv").values(), strict=True)
            ),
        )


def write_plots(folder: RunFolder, *, block: int = PLOT_BLOCK) -> list[Path]:
    """``plots/skills.png`` (Fig. 5 style) and ``plots/fig7.png`` from the folder's CSVs."""
    out: list[Path] = []
    skill_csvs = {s: folder.skills_dir / f"{s}.csv" for s in SKILLS}
    skill_csvs = {s: p for s, p in skill_csvs.items() if p.is_file()}
    if skill_csvs:
        curves = {s: read_csv(p) for s, p in skill_csvs.items()}
        out.append(plot_skill_curves(curves, folder.plots_dir / "skills.png", block=block))
    train = folder.curves_dir / "orient_train.csv"
    if train.is_file():
        out.append(plot_high_level({"": read_csv(train)}, folder.plots_dir / "fig7.png"))
    return out


def _skill_summary(records: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    out = {}
    for s, r in records.items():
        out[s] = {
            **dict(r["metrics"]),
            "gait_drop_rate": (r.get("gait_metrics") or {}).get("drop_rate"),
            "train_episodes": r["episodes"],
            "wall_seconds": r["wall_seconds"],
            "env_steps": r["env_steps"],
        }
    return out


def _timing(
    phase_timing: Mapping[str, Any],
    skill_records: Mapping[str, Any],
    train: OrientEpisodes,
    timing: Mapping[str, float],
    randomized_seconds: float,
    physics_speed: Mapping[str, float],
) -> dict[str, Any]:
    """``summary.json``'s ``timing``: wall seconds per phase, low-level actions, gripper s.
    ``phase_timing``: the run folder's ``timing.json`` (the skills' and the freezing's;
    ``freeze_seconds`` is None where options frozen by an earlier version were found);
    ``physics_speed``: the machine's ``mj_step`` calls/s before and after the phases."""
    skills_steps = sum(int(r["env_steps"]) for r in skill_records.values())
    orient_steps = int(train.low_level_actions.sum())
    return {
        "skills_wall_seconds": float(phase_timing.get("skills_phase_seconds", 0.0)),
        "freeze_seconds": phase_timing.get("freeze_phase_seconds"),  # None: not timed
        "skills_train_seconds": {s: r["wall_seconds"] for s, r in skill_records.items()},
        "orient_train_seconds": timing["orient_train_seconds"],
        "check_seconds": timing["check_seconds"],
        "evaluate_seconds": timing["evaluate_seconds"],
        "randomized_evaluate_seconds": randomized_seconds,
        "skills_env_steps": skills_steps,
        "orient_env_steps": orient_steps,
        "control_period_s": CONTROL_PERIOD_S,
        "skills_gripper_seconds": skills_steps * CONTROL_PERIOD_S,
        "orient_gripper_seconds": orient_steps * CONTROL_PERIOD_S,
        "physics_steps_per_second": dict(physics_speed),
    }


def phase_seconds(timing: Mapping[str, Any]) -> float:
    """The wall seconds of the phases in a summary's ``timing``, added up."""
    keys = ("skills_wall_seconds", "orient_train_seconds", "check_seconds", "evaluate_seconds")
    phases = sum(float(timing[k]) for k in keys) + float(timing["randomized_evaluate_seconds"])
    return phases + float(timing.get("freeze_seconds") or 0.0)


def build_summary(
    cfg: PipelineConfig,
    options: Any,
    high_level: HighLevelResult,
    skill_records: Mapping[str, Any],
    randomized: tuple[dict[str, Any] | None, float],
    phase_timing: Mapping[str, Any],
    physics_speed: Mapping[str, float],
    wall_seconds: float,
) -> dict[str, Any]:
    """``summary.json``: the greedy evaluation's headline numbers, how fast the high level
    learned, the skills' metrics and the timing (``wall_seconds``: the whole run's;
    ``phase_timing``: the folder's ``timing.json``; ``physics_speed``: the machine's speed,
    :mod:`~dexgrip.training.machine_speed`)."""
    agent, train, evaluation, checks, timing = high_level
    ev = evaluation.summary()
    return {
        "success_rate": ev["success_rate"],
        "median_high_level_actions": ev["median_high_level_actions"],
        "median_low_level_actions": ev["median_low_level_actions"],
        "drop_rate": ev["drop_rate"],
        "true_success_rate": ev["true_success_rate"],
        "randomized": randomized[0],
        "wall_seconds": wall_seconds,
        "robust_after": robust_after(checks, cfg.orient.check_episodes),
        "greedy_checks": len(checks),
        "stable_after": train.stable_after,
        "last_policy_change": train.last_change,
        "eval_episodes": len(evaluation),
        "train_episodes": len(train),
        "train": train.summary(),
        "skills_source": cfg.skills,
        "options": {o.skill: o.source for o in options},
        "mirror_symmetry": bool(getattr(agent, "symmetries", ())),  # orient.symmetry applied
        "skills": _skill_summary(skill_records),
        "timing": _timing(phase_timing, skill_records, train, timing, randomized[1], physics_speed),
        "seed": cfg.seed,
    }


RESULT_KEYS = (
    "success_rate",
    "median_high_level_actions",
    "median_low_level_actions",
    "drop_rate",
    "robust_after",
    "stable_after",
    "last_policy_change",
    "wall_seconds",
)
PAPER = {
    "success_rate": "-",
    "median_high_level_actions": "~12",
    "median_low_level_actions": "~60",
    "drop_rate": "~0.005",
    "robust_after": "~15 (robust)",
    "stable_after": "-",
    "last_policy_change": "~50 (converged)",
    "wall_seconds": "36000 (hardware)",
}


def _rate(value: Any) -> str:
    return "-" if value is None else f"{value:.1%}"


def _truth_lines(summary: Mapping[str, Any]) -> list[str]:
    """True success beside the declared one, and the randomised evaluation if there was one."""
    lines = [f"{'true_success_rate':<28} {_rate(summary.get('true_success_rate')):>12} {'-':>18}"]
    r = summary.get("randomized")
    if r:
        lines += [
            "",
            f"randomized grippers, {r['sensors']} sensors, {r['episodes']} starts: success "
            f"{_rate(r['success_rate'])} declared / {_rate(r['true_success_rate'])} true, "
            f"drops {r['drop_rate']:.3f} per attempt, median "
            f"{r['median_low_level_actions']:g} low-level actions",
        ]
    return lines


def _result_cell(summary: Mapping[str, Any], key: str) -> str:
    v = summary.get(key)
    if key in ("success_rate", "drop_rate") and v is not None:
        return f"{v:.1%}" if key == "success_rate" else f"{v:.3f}"
    if isinstance(v, float):
        return f"{v:.1f}"
    if v is None and key == "robust_after":
        return "never" if summary.get("greedy_checks") else "no checks"
    if v is None and key == "stable_after":
        few = summary.get("train_episodes", 0) < OrientEpisodes.STABLE_WINDOW
        return "too few episodes" if few else "never"
    return str(v)


def _skill_lines(summary: Mapping[str, Any]) -> list[str]:
    """Per learned skill: greedy success, drops (and its gait's), progress, time, frozen as."""
    skills = summary.get("skills") or {}
    used = summary.get("options") or {}
    if not skills:
        return []
    lines = [
        "",
        f"{'skill':<14} {'success':>8} {'drops':>6} {'(gait)':>6} {'progress/act':>13}"
        f" {'train s':>8}  frozen",
    ]
    for s, m in skills.items():
        frozen = {"agent": "learned", "hand_coded": "gait"}.get(used.get(s, ""), "")
        gait = m.get("gait_drop_rate")
        gait_cell = "-" if gait is None else f"{gait:.0%}"
        lines.append(
            f"{s:<14} {m['success_rate']:>8.0%} {m['drop_rate']:>6.0%} {gait_cell:>6} "
            f"{m['progress_per_action']:>9.2f} {m['unit']:<3} {m['wall_seconds']:>8.1f}"
            f"  {frozen}"
        )
    return lines


def summary_table(summary: Mapping[str, Any]) -> str:
    """The headline numbers beside the paper's, as a plain-text table (plus per-skill rows)."""
    lines = [f"{'metric':<28} {'this run':>12} {'paper':>18}", "-" * 60]
    for k in RESULT_KEYS:
        lines.append(f"{k:<28} {_result_cell(summary, k):>12} {PAPER[k]:>18}")
    lines += _truth_lines(summary)
    lines += _skill_lines(summary)
    return "\n".join(line.rstrip() for line in lines)
