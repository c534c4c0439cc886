"""Reward shaping of skill training on top of reward (1) (the paper's reward has none of it).

Without a drop penalty and a progress clip, agents learn to roll the ball off the tips for a
burst of rotation just before it falls. The grasp bonus shapes rotations towards cycles through
the ``grasp`` posture, where options can stop safely. Each term that applies is added to
``info["reward_terms"]`` (the clip replaces ``progress``), so the reward stays their sum.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from dexgrip.envs.skill_env import SkillEnv

__all__ = ["GRASP_BONUS_GAP", "SkillShaping"]

#: Actions after a return to the grasp levels before the grasp bonus is paid again.
GRASP_BONUS_GAP = 4
#: Seed of the one reset that reads the ``grasp`` posture's commanded levels.
GRASP_LEVELS_SEED = 0


class SkillShaping(gym.Wrapper):
    """Drop penalty, progress clip and grasp bonus on a wrapped :class:`SkillEnv`.

    Args:
        drop_penalty: added to the reward of the step that drops the ball (<= 0; 0 = off).
        progress_clip: rotations only: the ``progress`` term is clipped to +-this (deg per
            step; None = no clip). Ignored for ``lift`` and ``lower``.
        grasp_bonus: added when the commanded levels come back to the ``grasp`` posture's at
            least :data:`GRASP_BONUS_GAP` actions after the last such return (or the reset).
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        drop_penalty: float = 0.0,
        progress_clip: float | None = None,
        grasp_bonus: float = 0.0,
    ) -> None:
        super().__init__(env)
        skill_env = env.unwrapped
        if not isinstance(skill_env, SkillEnv):
            raise TypeError(f"SkillShaping wraps a SkillEnv, got {type(skill_env).__name__}")
        self.skill_env: SkillEnv = skill_env
        self.drop_penalty = float(drop_penalty)
        self.progress_clip = None if skill_env.spec_.kind != "rotate" else progress_clip
        self.grasp_bonus = float(grasp_bonus)
        self._grasp_levels: np.ndarray | None = None
        self._since_grasp = 0
        if self.grasp_bonus:
            self.grasp_levels()  # before any episode: this reset disturbs nothing

    def grasp_levels(self) -> np.ndarray:
        """Commanded levels of the ``grasp`` posture, read once from a reset to it: the first
        call resets the wrapped env, so make it before an episode (``__init__`` does)."""
        if self._grasp_levels is None:
            _, info = self.skill_env.reset(seed=GRASP_LEVELS_SEED, options={"posture": "grasp"})
            self._grasp_levels = np.asarray(info["levels"]).copy()
        return self._grasp_levels

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._since_grasp = 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, term, trunc, info = self.env.step(action)
        reward, info["reward_terms"], self._since_grasp = self.shape(
            reward, term, info, self._since_grasp
        )
        return obs, reward, term, trunc, info

    def shape(
        self, reward: SupportsFloat, terminated: bool, info: dict[str, Any], since_grasp: int
    ) -> tuple[SupportsFloat, dict[str, Any], int]:
        """One step's shaped reward and reward terms, from the env's ``reward``, ``terminated``
        and ``info`` (``levels``, ``reward_terms``, ``dropped``). ``since_grasp`` counts the
        actions since the last return to the grasp levels; returns its next value too, so a
        recorded episode can be shaped the same way outside the env."""
        terms = info["reward_terms"]
        if self.grasp_bonus and not terminated:
            since_grasp += 1
            if since_grasp >= GRASP_BONUS_GAP and np.array_equal(
                info["levels"], self.grasp_levels()
            ):
                since_grasp = 0
                reward = float(reward) + self.grasp_bonus
                terms = {**terms, "grasp_bonus": self.grasp_bonus}
        if self.progress_clip is not None:
            raw = terms.get("progress", 0.0)
            clipped = min(max(raw, -self.progress_clip), self.progress_clip)
            if clipped != raw:
                reward = float(reward) - raw + clipped
                terms = {**terms, "progress": clipped}
        if self.drop_penalty and info["dropped"]:
            reward = float(reward) + self.drop_penalty
            terms = {**terms, "drop_penalty": self.drop_penalty}
        return reward, terms, since_grasp
