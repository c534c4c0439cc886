"""The one place where dexgrip's env ids are registered with Gymnasium."""

from __future__ import annotations

import gymnasium as gym

#: Low-level steps after which a skill episode is truncated.
SKILL_MAX_EPISODE_STEPS = 100
#: Actions after which a skill training episode is truncated (``SkillTrainingConfig.max_steps``'s
#: default; pass ``max_episode_steps`` to ``gym.make`` for a config's).
SKILL_TRAINING_MAX_EPISODE_STEPS = 40
#: High-level actions after which an orientation episode is truncated.
ORIENT_MAX_EPISODE_STEPS = 50


def register_envs() -> None:
    """Register ``dexgrip/Skill-v0``, ``dexgrip/SkillTraining-v0`` (the env skills are trained
    on: Skill-v0 with varied starts, shaping and the agent's view) and ``dexgrip/Orient-v0``.
    Idempotent."""
    if "dexgrip/Skill-v0" not in gym.registry:
        gym.register(
            id="dexgrip/Skill-v0",
            entry_point="dexgrip.envs.skill_env:SkillEnv",
            max_episode_steps=SKILL_MAX_EPISODE_STEPS,
        )
    if "dexgrip/SkillTraining-v0" not in gym.registry:
        gym.register(
            id="dexgrip/SkillTraining-v0",
            entry_point="dexgrip.training.skill_training_env:skill_training_env",
            max_episode_steps=SKILL_TRAINING_MAX_EPISODE_STEPS,
        )
    if "dexgrip/Orient-v0" not in gym.registry:
        gym.register(
            id="dexgrip/Orient-v0",
            entry_point="dexgrip.hierarchy.orient_env:OrientEnv",
            max_episode_steps=ORIENT_MAX_EPISODE_STEPS,
        )
