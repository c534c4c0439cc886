"""The observation modes of the skill layer, each defined once.

Two different questions have an "observation mode":

- How :class:`~dexgrip.envs.skill_env.SkillEnv` encodes the measured actor positions
  (its ``obs_mode``): :data:`SKILL_ENV_OBS_MODES`.
- What a skill *agent* is fed (a view built from the env's discrete observation and the
  commanded levels in ``info["levels"]``): :data:`AGENT_VIEWS`, of which a frozen option can
  feed :data:`OPTION_VIEWS`. :func:`agent_observation` builds a view, :class:`AgentView`
  wraps an env in one.

The measured levels alone alias the z gaits (the same levels at two phases of the cycle,
because a finger pressing on the ball stalls between levels); the commanded levels are what
the controller sends and are known on hardware too.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = [
    "AGENT_VIEWS",
    "OPTION_VIEWS",
    "SKILL_ENV_OBS_MODES",
    "AgentView",
    "agent_observation",
    "agent_observation_space",
]

#: ``SkillEnv(obs_mode=...)``: ``"discrete"`` (nearest level of each measured actor position)
#: or ``"continuous"`` (positions scaled to [-1, 1]).
SKILL_ENV_OBS_MODES: tuple[str, ...] = ("discrete", "continuous")
#: What a skill agent sees: ``"measured"`` (the env's observation, the paper's state),
#: ``"commanded"`` (``info["levels"]``, 12 values) or ``"both"`` (measured then commanded, 24).
AGENT_VIEWS: tuple[str, ...] = ("measured", "commanded", "both")
#: The views a frozen option (:class:`dexgrip.hierarchy.Option`) can feed its policy.
OPTION_VIEWS: tuple[str, ...] = ("measured", "both")


def check_view(view: str, allowed: tuple[str, ...] = AGENT_VIEWS) -> str:
    """``view`` if it is one of ``allowed``, else a ``ValueError`` naming them."""
    if view not in allowed:
        raise ValueError(f"observation must be one of {allowed}, got {view!r}")
    return view


def agent_observation(obs: np.ndarray, levels: Any, view: str) -> np.ndarray:
    """A skill agent's ``view`` of one step: ``obs``, the commanded ``levels`` or both (24).

    ``levels``: ``info["levels"]`` of the same step (unused, and may be None, for
    ``"measured"``).
    """
    if view == "measured":
        return obs
    check_view(view)
    commanded = np.asarray(levels, dtype=np.int64)
    if view == "commanded":
        return commanded
    return np.concatenate([np.asarray(obs, dtype=np.int64), commanded])


def agent_observation_space(space: spaces.Space, view: str) -> spaces.Space:
    """The space of ``view`` over a ``SkillEnv`` observation ``space`` (discrete for
    ``"commanded"`` and ``"both"``, whose levels have the measured levels' range)."""
    check_view(view)
    if view == "both":
        nvec = space.nvec  # type: ignore[attr-defined]
        return spaces.MultiDiscrete(np.concatenate([nvec, nvec]))
    return space


class AgentView(gym.Wrapper):
    """Feeds the agent :func:`agent_observation` of each step (``view`` in :data:`AGENT_VIEWS`)."""

    def __init__(self, env: gym.Env, view: str = "measured") -> None:
        super().__init__(env)
        self.view = check_view(view)
        self.observation_space = agent_observation_space(env.observation_space, view)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        return agent_observation(obs, info.get("levels"), self.view), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, term, trunc, info = self.env.step(action)
        return agent_observation(obs, info.get("levels"), self.view), reward, term, trunc, info
