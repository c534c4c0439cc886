"""The observation modes of the skill layer, each defined once.

Two different questions have an "observation mode":

- How :class:`~dexgrip.envs.skill_env.SkillEnv` encodes the measured actor positions
  (its ``obs_mode``): :data:`SKILL_ENV_OBS_MODES`.
- What a skill *agent* is fed (a view built from the env's discrete observation and the
  step's info: the commanded levels in ``info["levels"]``, and for ``"sensed"`` the ball's
  sensors, binned): :data:`AGENT_VIEWS`, of which a frozen option can feed
  :data:`OPTION_VIEWS`. :func:`agent_observation` builds a view, :class:`AgentView` wraps an
  env in one.

The measured levels alone alias the z gaits (the same levels at two phases of the cycle,
because a finger pressing on the ball stalls between levels); the commanded levels are what
the controller sends and are known on hardware too.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = [
    "AGENT_VIEWS",
    "COMMANDED_VIEWS",
    "LABELLED_VIEWS",
    "LIFT_EDGES",
    "OPTION_VIEWS",
    "RATE_EDGES",
    "SKILL_ENV_OBS_MODES",
    "AgentView",
    "agent_observation",
    "agent_observation_space",
    "sensor_bins",
]

#: ``SkillEnv(obs_mode=...)``: ``"discrete"`` (nearest level of each measured actor position)
#: or ``"continuous"`` (positions scaled to [-1, 1]).
SKILL_ENV_OBS_MODES: tuple[str, ...] = ("discrete", "continuous")
#: What a skill agent sees: ``"measured"`` (the env's observation, the paper's state),
#: ``"commanded"`` (``info["levels"]``, 12 values), ``"both"`` (measured then commanded, 24)
#: or ``"sensed"`` (``"both"`` then the ball's sensors binned by :func:`sensor_bins`, 26).
AGENT_VIEWS: tuple[str, ...] = ("measured", "commanded", "both", "sensed")
#: The views a frozen option (:class:`dexgrip.hierarchy.Option`) can feed its policy.
OPTION_VIEWS: tuple[str, ...] = ("measured", "commanded", "both", "sensed")
#: The views whose space is another's (12 levels, as ``"measured"``): a skill agent trained on
#: one is labelled with it (``labels["observation"]``), since its space cannot tell.
LABELLED_VIEWS: tuple[str, ...] = ("commanded",)
#: The views whose values 12-23 are the commanded levels (a gait can be followed on them).
COMMANDED_VIEWS: tuple[str, ...] = ("both", "sensed")
#: Bin edges (m) of ``info["lift"]``, the IR height past the lifting threshold.
LIFT_EDGES: tuple[float, ...] = (0.0, 0.008, 0.016)
#: Bin edges (rad/s) of the IMU's turning rate, the norm of ``info["gyro"]``.
RATE_EDGES: tuple[float, ...] = (0.2, 0.8, 2.0)


def check_view(view: str, allowed: tuple[str, ...] = AGENT_VIEWS) -> str:
    """``view`` if it is one of ``allowed``, else a ``ValueError`` naming them."""
    if view not in allowed:
        raise ValueError(f"observation must be one of {allowed}, got {view!r}")
    return view


def sensor_bins(info: Mapping[str, Any]) -> tuple[int, int]:
    """The ball's sensors of one step, binned: ``info["lift"]`` by :data:`LIFT_EDGES` and the
    norm of ``info["gyro"]`` by :data:`RATE_EDGES` (a NaN or infinite reading, a sensor
    glitch, is bin 0)."""
    lift = float(info["lift"])
    rate = math.hypot(*(float(g) for g in info["gyro"]))
    return _bin(LIFT_EDGES, lift), _bin(RATE_EDGES, rate)


def _bin(edges: tuple[float, ...], value: float) -> int:
    return bisect.bisect_right(edges, value) if math.isfinite(value) else 0


def agent_observation(obs: np.ndarray, info: Mapping[str, Any] | None, view: str) -> np.ndarray:
    """A skill agent's ``view`` of one step from its ``obs`` and ``info``: ``obs``, the
    commanded levels (``info["levels"]``), both (24), or both and :func:`sensor_bins` (26).

    ``info``: the same step's (unused, and may be None, for ``"measured"``).
    """
    if view == "measured":
        return obs
    check_view(view)
    if info is None:
        raise ValueError(f"observation {view!r} needs the step's info (levels, sensors)")
    commanded = np.asarray(info["levels"], dtype=np.int64)
    if view == "commanded":
        return commanded
    parts = [np.asarray(obs, dtype=np.int64), commanded]
    if view == "sensed":
        parts.append(np.asarray(sensor_bins(info), dtype=np.int64))
    return np.concatenate(parts)


def agent_observation_space(space: spaces.Space, view: str) -> spaces.Space:
    """The space of ``view`` over a ``SkillEnv`` observation ``space`` (discrete for
    ``"commanded"``, ``"both"`` and ``"sensed"``; levels have the measured levels' range)."""
    check_view(view)
    if view in COMMANDED_VIEWS:
        nvec = space.nvec  # type: ignore[attr-defined]
        parts = [nvec, nvec]
        if view == "sensed":
            parts.append(np.array([len(LIFT_EDGES) + 1, len(RATE_EDGES) + 1]))
        return spaces.MultiDiscrete(np.concatenate(parts))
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
        return agent_observation(obs, info, self.view), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, term, trunc, info = self.env.step(action)
        return agent_observation(obs, info, self.view), reward, term, trunc, info
