"""The env skills are trained on: ``dexgrip/SkillTraining-v0``.

``SkillEnv`` (reward (1)) in :class:`~dexgrip.envs.starts.SkillStarts` (varied starts),
:class:`~dexgrip.envs.shaping.SkillShaping` (drop penalty, progress clip, grasp bonus) and
:class:`~dexgrip.envs.observations.AgentView` (the agent's view), in that order. Its task
starts play the hierarchy (:class:`HierarchyHandOver`), which is why it is put together here
and not in :mod:`dexgrip.envs`. ``gym.make("dexgrip/SkillTraining-v0", skill=..., ...)`` and
:func:`make_skill_env` build the same env.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip.envs.observations import AgentView
from dexgrip.envs.shaping import SkillShaping
from dexgrip.envs.skill_env import SEED_BOUND, SkillEnv
from dexgrip.envs.starts import (
    CHAIN_STEPS,
    MAX_CONTINUES,
    TASK_OPTIONS,
    SkillStarts,
    start_env_kwargs,
)
from dexgrip.hierarchy import OptionSet, OrientEnv
from dexgrip.hierarchy.rule import ExploringRulePolicy
from dexgrip.registration import SKILL_TRAINING_MAX_EPISODE_STEPS

__all__ = ["TASK_EXPLORE", "HierarchyHandOver", "make_skill_env", "skill_training_env"]

#: Share of random options in a task start (the rest follow the rule policy).
TASK_EXPLORE = 0.3


class HierarchyHandOver:
    """Task starts: play the hierarchy until it would hand the ball to the skill.

    An :class:`~dexgrip.hierarchy.OrientEnv` on the skill env's backend (made at the first
    call), started from the seat with a random orientation, runs the hand-coded options under
    the rule policy with :data:`TASK_EXPLORE` random choices (as in
    :mod:`dexgrip.training.qualify`) for the lift and ``0..task_options`` further options.
    The options and the high-level state are the defaults (gaits with their standard
    termination, the tilts stopping on top or beside it; 5 deg margins), whatever ``[option]`` says.
    Called as ``hand_over(rng)``: True if the ball is held and the task not yet done, so the
    skill may continue from there.
    """

    def __init__(self, skill_env: SkillEnv, task_options: int = TASK_OPTIONS) -> None:
        is_int = isinstance(task_options, int | np.integer) and not isinstance(task_options, bool)
        if not (is_int and task_options >= 0):
            raise ValueError(f"task_options must be an integer >= 0, got {task_options!r}")
        self.skill_env = skill_env
        self.task_options = int(task_options)
        self._env: OrientEnv | None = None

    def __call__(self, rng: np.random.Generator) -> bool:
        skill_env = self.skill_env
        if self._env is None:
            self._env = OrientEnv(
                OptionSet.hand_coded(),
                backend=skill_env.backend,
                skill_kwargs=start_env_kwargs(skill_env),
            )
        obs, info = self._env.reset(seed=int(rng.integers(SEED_BOUND)))
        policy = ExploringRulePolicy(TASK_EXPLORE, int(rng.integers(SEED_BOUND)))
        for _ in range(1 + int(rng.integers(self.task_options + 1))):
            action = policy.act(obs, action_mask=info["action_mask"])
            obs, _, terminated, _, info = self._env.step(action)
            if info["dropped"] or terminated:  # lost, or the task is done: no hand-over
                return False
        return skill_env.ball_in_hand(info["height"])

    def close(self) -> None:
        if self._env is not None:
            self._env.close()  # shares the backend, which it does not own


def skill_training_env(
    skill: str,
    *,
    warmup_steps: int = 0,
    chain_prob: float = 0.0,
    chain_steps: int = CHAIN_STEPS,
    task_prob: float = 0.0,
    task_options: int = TASK_OPTIONS,
    continue_prob: float = 0.0,
    max_continues: int = MAX_CONTINUES,
    drop_penalty: float = 0.0,
    progress_clip: float | None = None,
    grasp_bonus: float = 0.0,
    observation: str = "measured",
    **skill_env_kwargs: Any,
) -> gym.Env:
    """``dexgrip/SkillTraining-v0``'s entry point: ``SkillEnv(skill, **skill_env_kwargs)``
    with varied starts, shaping and the agent's ``observation`` view (no time limit)."""
    if "max_steps" in skill_env_kwargs:
        raise TypeError(
            "dexgrip/SkillTraining-v0 takes no max_steps=; pass gym.make(..., "
            "max_episode_steps=N) (or use make_skill_env(skill, max_steps=N))"
        )
    env = SkillEnv(skill, **skill_env_kwargs)
    starts = SkillStarts(
        env,
        warmup_steps=warmup_steps,
        chain_prob=chain_prob,
        chain_steps=chain_steps,
        task_prob=task_prob,
        task_start=HierarchyHandOver(env, task_options),
        continue_prob=continue_prob,
        max_continues=max_continues,
    )
    shaped = SkillShaping(
        starts, drop_penalty=drop_penalty, progress_clip=progress_clip, grasp_bonus=grasp_bonus
    )
    return AgentView(shaped, observation)


def make_skill_env(
    skill: str,
    *,
    max_steps: int = SKILL_TRAINING_MAX_EPISODE_STEPS,
    env_kwargs: Mapping[str, Any] | None = None,
    **training: Any,
) -> gym.Env:
    """:func:`skill_training_env` (``training``: its start, shaping and observation
    keywords; ``env_kwargs``: ``SkillEnv``'s) in a ``max_steps`` time limit."""
    env = skill_training_env(skill, **training, **dict(env_kwargs or {}))
    return gym.wrappers.TimeLimit(env, max_episode_steps=max_steps)
