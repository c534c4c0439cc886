"""Freezing a run's skills into ``options/`` (an :class:`~dexgrip.hierarchy.OptionSet`), with
qualification of the learned ones against their gaits.

:func:`freeze_options` writes the folder once and loads it back, so a fresh and a resumed run
use the same bytes. A learned skill is kept only where it is better than its gait on one
measure in the task and worse on none (:func:`dexgrip.training.qualify.qualify_options`); a
skill whose own evaluation dropped the ball too often is not tried at all (:func:`screen_skill`).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from dexgrip.agents import load_agent
from dexgrip.constants import SKILLS
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.training.config import PipelineConfig
from dexgrip.training.qualify import MIN_RUNS, Qualification, qualify_options
from dexgrip.training.run_folder import RunFolder, atomic_write_json, read_json

__all__ = [
    "MAX_SKILL_DROP_RATE",
    "QUALIFY_SEED_OFFSET",
    "freeze_options",
    "learned_option",
    "qualify_as_configured",
    "screen_skill",
]

#: Learned skills whose own evaluation dropped the ball more often than this (and than their
#: gait on the same starts) are not tried.
MAX_SKILL_DROP_RATE = 0.1
#: Offset from ``run.seed`` of the qualification tasks' seed.
QUALIFY_SEED_OFFSET = 7919


def learned_option(skills_dir: Path, skill: str, cfg: PipelineConfig) -> Option:
    """The frozen option of a trained skill: ``Option(skill, agent,
    **cfg.learned_option_kwargs(skill))``: ``home_at_end=True``, the skill's observation mode,
    ``[option]``."""
    agent = load_agent(skills_dir / f"{skill}.npz")
    return Option(skill, agent, **cfg.learned_option_kwargs(skill))


def _options_of_run(folder: RunFolder, cfg: PipelineConfig) -> OptionSet:
    """The options the config asks for, before they are frozen."""
    term = dict(cfg.option)
    if cfg.skills == "learned":
        opts = OptionSet([learned_option(folder.skills_dir, s, cfg) for s in SKILLS])
        return _qualified(folder, opts, cfg) if cfg.qualify_episodes else opts
    if cfg.skills == "hand-coded":
        return OptionSet.hand_coded(**term)
    opts = OptionSet.load(cfg.skills)
    return opts.with_termination(**term) if term else opts


def freeze_options(folder: RunFolder, cfg: PipelineConfig) -> OptionSet:
    """Write ``options/`` (once) and load it back.

    Learned options: :func:`learned_option`; hand-coded ones:
    :func:`~dexgrip.hierarchy.hand_coded_option` with ``cfg.option``.
    """
    if not (folder.options_dir / "manifest.json").is_file():
        _options_of_run(folder, cfg).save(folder.options_dir)
    loaded = OptionSet.load(folder.options_dir)
    return loaded.with_termination(**cfg.option) if cfg.option else loaded


def screen_skill(record: dict[str, Any]) -> dict[str, float] | None:
    """Why a trained skill (its ``skills/SKILL.json`` record) is not tried in context, or
    None: its evaluation dropped the ball in more than :data:`MAX_SKILL_DROP_RATE` of the
    episodes and more often than its gait on the same starts (``gait_metrics``; records
    without it use the threshold alone). A skill that learned in the task (``objective =
    "task"``) is not screened: its own evaluation runs it past the option's end."""
    if record.get("config", {}).get("objective") == "task":
        return None
    drops = float(record.get("metrics", {}).get("drop_rate", 1.0))
    gait = record.get("gait_metrics")
    gait_drops = float(gait.get("drop_rate", 0.0)) if isinstance(gait, dict) else 0.0
    if drops > max(MAX_SKILL_DROP_RATE, gait_drops):
        return {"drop_rate": drops, "gait_drop_rate": gait_drops}
    return None


def _screened(
    folder: RunFolder, opts: OptionSet, cfg: PipelineConfig
) -> tuple[OptionSet, dict[str, dict[str, float]]]:
    """``opts`` with each screened-out skill replaced by its gait, and why each was. Options
    with ``min_visits`` are not screened: the skill's own evaluation ran its greedy policy."""
    screened, rejected = [], {}
    for option in opts:
        meta = folder.skills_dir / f"{option.skill}.json"
        record = read_json(meta, f"metrics of skill {option.skill}")
        reason = None if option.min_visits else screen_skill(record)
        if reason is not None:
            screened.append(hand_coded_option(option.skill, **cfg.option))
            rejected[option.skill] = reason
        else:
            screened.append(option)
    candidates = OptionSet(screened)
    candidates.files = {s: f for s, f in opts.files.items() if s not in rejected}
    return candidates, rejected


def _write_report(
    folder: RunFolder,
    cfg: PipelineConfig,
    rejected: dict[str, dict[str, float]],
    report: list[Qualification],
) -> None:
    folder.options_dir.mkdir(parents=True, exist_ok=True)
    skills = [
        {
            "skill": r.skill,
            "kept_learned": r.kept_learned,
            "reason": r.reason,
            "stages": [asdict(c) for c in r.stages],
        }
        for r in report
    ]
    atomic_write_json(
        folder.options_dir / "qualification.json",
        {
            "episodes": cfg.qualify_episodes,
            "confirm_episodes": cfg.qualify_confirm_episodes,
            "randomized": cfg.randomize.qualify,
            **(_randomized_settings(cfg) if cfg.randomize.qualify else {}),
            "min_runs": MIN_RUNS,
            "max_skill_drop_rate": MAX_SKILL_DROP_RATE,
            "screened_out": rejected,
            "skills": skills,
        },
    )


def _randomized_settings(cfg: PipelineConfig) -> dict[str, Any]:
    """The report's record of the randomised trials' sensors and ranges."""
    ranges = cfg.physics_ranges().to_dict()
    return {"randomized_sensors": cfg.evaluation_sensors, "randomized_ranges": ranges}


def _qualified(folder: RunFolder, opts: OptionSet, cfg: PipelineConfig) -> OptionSet:
    """Keep each learned skill only where it is better than its gait on one measure in the
    task and worse on none (:func:`~dexgrip.training.qualify.qualify_options`), after
    :func:`screen_skill`; the report goes to ``options/qualification.json``."""
    candidates, rejected = _screened(folder, opts, cfg)
    chosen, report = qualify_as_configured(candidates, cfg)
    _write_report(folder, cfg, rejected, report)
    return chosen


def qualify_as_configured(
    options: OptionSet, cfg: PipelineConfig, workers: int | None = None
) -> tuple[OptionSet, list[Qualification]]:
    """:func:`~dexgrip.training.qualify.qualify_options` of ``options`` with the run config's
    qualification: its episodes, seed (``seed + QUALIFY_SEED_OFFSET``), margins, ``[option]``,
    drawn grippers where ``randomize.qualify`` is on, in ``workers`` (default the run's)."""
    return qualify_options(
        options,
        episodes=cfg.qualify_episodes,
        confirm_episodes=cfg.qualify_confirm_episodes,
        seed=cfg.seed + QUALIFY_SEED_OFFSET,
        env_kwargs=cfg.orient.margins(),
        hand_overrides=dict(cfg.option),
        workers=cfg.workers if workers is None else workers,
        randomized=cfg.randomized_world() if cfg.randomize.qualify else None,
    )
