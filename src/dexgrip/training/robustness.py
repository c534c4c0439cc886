"""How skills and the whole task hold up on grippers that are not the nominal model.

:func:`robustness_rows` runs each skill's policy and the orientation task under the nominal
model, under each one-at-a-time perturbation (every range of :class:`PhysicsRanges` set to its
low and to its high end, the rest nominal) and under the full randomisation, and returns one
row per (condition, subject) with the speed, drops and success (declared and true).
``dexgrip robustness`` writes them as CSV, Markdown and a plot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from dexgrip.backends.mujoco_backend import MujocoBackend
from dexgrip.backends.randomization import NOMINAL, PhysicsRanges
from dexgrip.constants import MM_PER_M, SKILLS
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.hierarchy.options import Option, OptionSet
from dexgrip.hierarchy.orient_env import OrientEnv
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.training.truth import true_success

#: Columns of a robustness row, in the order of the CSV.
ROBUSTNESS_COLUMNS = (
    "condition",
    "subject",
    "episodes",
    "progress_per_action",
    "relative_speed",
    "drop_rate",
    "success_rate",
    "true_success_rate",
    "median_low_level_actions",
)
#: Where a skill starts when it is measured alone: the grasp, as the task hands it over.
SKILL_STEPS = 40
#: High-level actions after which a task episode counts as failed.
TASK_MAX_ACTIONS = 50


@dataclass(frozen=True)
class Condition:
    """A named set of ranges to draw grippers from."""

    name: str
    ranges: PhysicsRanges


def conditions(
    ranges: PhysicsRanges | None = None, *, one_at_a_time: bool = True
) -> list[Condition]:
    """Nominal, each range at its low and high end (the rest nominal), then all of ``ranges``."""
    ranges = ranges or PhysicsRanges()
    out = [Condition("nominal", NOMINAL)]
    if one_at_a_time:
        for f in fields(PhysicsRanges):
            value = getattr(ranges, f.name)
            nominal = getattr(NOMINAL, f.name)
            if f.name.startswith("push_") and f.name != "push_rate":
                continue  # a push's force and length only matter with pushes: see push_rate
            for end, v in _ends(value):
                if v == nominal or (isinstance(nominal, tuple) and (v, v) == nominal):
                    continue
                point = (v, v) if isinstance(value, tuple) else v
                out.append(Condition(f"{f.name}={end}", ranges.only(f.name, point)))
    out.append(Condition("randomized", ranges))
    return out


def _ends(value: Any) -> Iterator[tuple[str, float]]:
    if isinstance(value, tuple):
        yield f"{value[0]:g}", value[0]
        yield f"{value[1]:g}", value[1]
    else:
        yield f"{value:g}", value


def skill_metrics(
    option: Option,
    ranges: PhysicsRanges,
    *,
    sensors: str,
    episodes: int,
    seed: int,
) -> dict[str, float]:
    """An option's policy from its skill's start posture for up to :data:`SKILL_STEPS` actions:
    progress per action (deg, or mm for lift and lower) and the share of episodes that
    dropped the ball (for lower: that fell)."""
    skill = option.skill
    backend = MujocoBackend(sensors=sensors, seed=seed)
    env = SkillEnv(skill, backend=backend, randomize=ranges)
    progress, drops = [], 0
    try:
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            start_height = info["height"]
            option.begin()
            turned, steps = 0.0, 0
            for _ in range(SKILL_STEPS):
                action = option.act(option.policy_observation(obs, info))
                obs, _, terminated, truncated, info = env.step(action)
                turned += info["angle_change"]
                steps += 1
                if terminated or truncated:
                    break
            if skill in ("lift", "lower"):
                turned = MM_PER_M * abs(info["height"] - start_height)
            dropped = bool(info["dropped"]) and skill != "lower"
            drops += int(dropped or (skill == "lower" and info["reward_terms"].get("fall", 0) < 0))
            progress.append(turned / steps)
    finally:
        env.close()
        backend.close()
    return {
        "episodes": episodes,
        "progress_per_action": float(np.mean(progress)),
        "drop_rate": drops / episodes,
    }


def task_metrics(
    options: OptionSet,
    ranges: PhysicsRanges,
    *,
    sensors: str,
    episodes: int,
    seed: int,
    policy: Any = None,
) -> dict[str, float]:
    """The orientation task under ``policy`` (default: the hand-coded high level)."""
    policy = policy or QuadrantRulePolicy()
    backend = MujocoBackend(sensors=sensors, seed=seed)
    env = OrientEnv(options, backend=backend, randomize=ranges)
    low, declared, truth, drops = [], 0, 0, 0
    try:
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            done, actions = False, 0
            while not done and actions < TASK_MAX_ACTIONS:
                obs, _, done, _, info = env.step(policy.act(obs, greedy=True))
                actions += 1
            low.append(info["low_level_steps"])
            declared += int(info["success"])
            truth += int(bool(true_success(env)))
            drops += info["drops"]
    finally:
        env.close()
        backend.close()
    return {
        "episodes": episodes,
        "success_rate": declared / episodes,
        "true_success_rate": truth / episodes,
        "drop_rate": drops / episodes,
        "median_low_level_actions": float(np.median(low)),
    }


def robustness_rows(
    options: OptionSet,
    *,
    ranges: PhysicsRanges | None = None,
    sensors: str = "realistic",
    skill_episodes: int = 10,
    task_episodes: int = 50,
    seed: int = 0,
    skills: Sequence[str] = SKILLS,
    task: bool = True,
    one_at_a_time: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """One row per (condition, skill or ``task``); see :data:`ROBUSTNESS_COLUMNS`.

    Every condition uses the same seeds, so rows differ by the gripper, not by the starts.
    ``relative_speed`` is a skill's progress per action over its nominal one.
    """
    rows: list[dict[str, Any]] = []
    nominal_speed: dict[str, float] = {}
    by_skill = {o.skill: o for o in options}
    for cond in conditions(ranges, one_at_a_time=one_at_a_time):
        for skill in skills:
            if progress is not None:
                progress(f"{cond.name}: {skill}")
            m = skill_metrics(
                by_skill[skill],
                cond.ranges,
                sensors=sensors,
                episodes=skill_episodes,
                seed=seed,
            )
            speed = m["progress_per_action"]
            nominal_speed.setdefault(skill, speed)
            base = nominal_speed[skill]
            rows.append(
                _row(cond.name, skill, m, relative_speed=speed / base if base else math.nan)
            )
        if task:
            if progress is not None:
                progress(f"{cond.name}: task")
            m = task_metrics(
                options, cond.ranges, sensors=sensors, episodes=task_episodes, seed=seed
            )
            rows.append(_row(cond.name, "task", m))
    return rows


def _row(condition: str, subject: str, metrics: dict[str, float], **extra: float) -> dict:
    row: dict[str, Any] = {c: math.nan for c in ROBUSTNESS_COLUMNS}
    row.update(condition=condition, subject=subject, **metrics, **extra)
    return row


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a Markdown table (skills: speed relative to nominal and drops; task:
    declared and true success, drops, median low-level actions)."""
    lines = [
        "| condition | subject | episodes | progress / action | vs nominal | drops | success "
        "(declared / true) | median low-level |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['condition']} | {r['subject']} | {r['episodes']} | "
            f"{_fmt(r['progress_per_action'], '.2f')} | {_fmt(r['relative_speed'], '.0%')} | "
            f"{_fmt(r['drop_rate'], '.1%')} | {_pair(r)} | "
            f"{_fmt(r['median_low_level_actions'], 'g')} |"
        )
    return "\n".join(lines) + "\n"


def _pair(r: dict[str, Any]) -> str:
    if not _finite(r["success_rate"]):
        return ""
    return f"{r['success_rate']:.1%} / {r['true_success_rate']:.1%}"


def _fmt(value: Any, spec: str) -> str:
    return format(value, spec) if _finite(value) else ""


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)
