"""Recording episodes of any dexgrip policy as a Minari dataset (``dexgrip record``).

A policy here sees what an agent sees, the observation and the info of the last step, and
picks the next action: the hand-coded gait of a skill, a saved skill agent, a high-level agent
over frozen options, the hand-coded high-level rule, or uniformly random actions (among the
options that can start, on the orientation task). :func:`record` plays ``steps`` actions of
one on a ``dexgrip/Skill-v0`` or ``dexgrip/Orient-v0`` env made by ``gym.make`` and writes
them with :func:`dexgrip.training.datasets.write_dataset` (layout there).
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Protocol

import numpy as np

from dexgrip._version import __version__
from dexgrip.backends.sensors import SENSOR_PROFILES
from dexgrip.constants import SEED_BOUND
from dexgrip.envs.observations import agent_observation
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.training.datasets import LAYOUT_VERSION, EpisodeRecord, write_dataset

__all__ = [
    "READING_ALIASES",
    "GaitPolicy",
    "HighLevelPolicy",
    "RandomActions",
    "RecordingPolicy",
    "RulePolicy",
    "SkillAgentPolicy",
    "record",
    "record_episodes",
    "step_info",
]


class RecordingPolicy(Protocol):
    """What :func:`record` plays: ``reset()`` per episode, then ``act(obs, info)`` per step."""

    name: str

    def reset(self) -> None: ...

    def act(self, obs: Any, info: Mapping[str, Any]) -> int: ...

    def describe(self) -> dict[str, Any]: ...


class GaitPolicy:
    """The hand-coded gait of ``skill`` (open loop)."""

    name = "gait"

    def __init__(self, skill: str) -> None:
        self.gait = HandCodedSkill(skill)

    def reset(self) -> None:
        self.gait.reset()

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        return self.gait.act(obs)

    def describe(self) -> dict[str, Any]:
        return {"skill": self.gait.skill}


class SkillAgentPolicy:
    """A saved skill agent, greedy, on its observation (one of ``AGENT_VIEWS``)."""

    name = "agent"

    def __init__(self, agent: Any, observation: str, source: str = "") -> None:
        self.agent = agent
        self.observation = observation
        self.source = source

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        view = agent_observation(obs, info, self.observation)
        return int(self.agent.act(view, greedy=True))

    def describe(self) -> dict[str, Any]:
        return {"agent": self.source, "observation": self.observation}


class HighLevelPolicy:
    """A high-level agent over options, greedy (with the env's action mask if it takes one)."""

    name = "agent"

    def __init__(self, agent: Any, source: str = "", options: str = "") -> None:
        self.agent = agent
        self.source = source
        self.options = options
        self._masks = "action_mask" in inspect.signature(agent.act).parameters

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        if self._masks and "action_mask" in info:
            return int(self.agent.act(obs, greedy=True, action_mask=info["action_mask"]))
        return int(self.agent.act(obs, greedy=True))

    def describe(self) -> dict[str, Any]:
        return {"agent": self.source, "options": self.options}


class RulePolicy:
    """The hand-coded high-level rule (:class:`dexgrip.hierarchy.rule.QuadrantRulePolicy`)."""

    name = "rule"

    def __init__(self, options: str = "") -> None:
        self.rule = QuadrantRulePolicy()
        self.options = options

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        return self.rule.act(obs)

    def describe(self) -> dict[str, Any]:
        return {"options": self.options}


class RandomActions:
    """Uniformly random actions of ``n`` from ``seed``; only those ``info["action_mask"]``
    allows, where the env gives a mask (the orientation task)."""

    name = "random"

    def __init__(self, n: int, seed: int) -> None:
        self.n = int(n)
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        mask = info.get("action_mask")
        if mask is None:
            return int(self.rng.integers(self.n))
        return int(self.rng.choice(np.flatnonzero(np.asarray(mask))))

    def describe(self) -> dict[str, Any]:
        return {"seed": self.seed}


#: Env info entries that repeat a field of the sensors' reading (info key -> field): the
#: skill env's and the task's; a dataset keeps them once, in ``infos["sensors"]``.
READING_ALIASES = {
    "height": "ball_height",
    "ball_quat": "ball_quat",
    "ball_euler": "ball_euler",
    "gyro": "gyro",
    "time": "time",
}


def step_info(env: Any, info: Mapping[str, Any]) -> dict[str, Any]:
    """What a dataset stores of one step: the env's info without ``physics`` (episode
    metadata) and without the entries that repeat the reading (:data:`READING_ALIASES`), the
    sensors' reading (``sensors``) and, where the backend has it, the ground truth at the same
    instant (``truth``)."""
    base = env.unwrapped
    reading = base.reading
    out = {k: v for k, v in info.items() if k != "physics"}
    if reading is not None:  # by key, at every step alike: a column is stored or not
        for key in READING_ALIASES:
            out.pop(key, None)
        out["sensors"] = reading
    if getattr(base.backend, "supports_ground_truth", False):
        out["truth"] = base.backend.ground_truth()
    return out


def _profile_name(backend: Any) -> str:
    profile = getattr(backend, "sensor_profile", None)
    if profile is None:
        return "hardware"
    return next((n for n, p in SENSOR_PROFILES.items() if p == profile), "custom")


def _episode_meta(env: Any, policy: RecordingPolicy, info: Mapping[str, Any]) -> dict[str, Any]:
    base = env.unwrapped
    return {
        "policy": policy.name,
        "env": "skill" if hasattr(base, "skill") else "orient",
        "skill": getattr(base, "skill", ""),
        "sensors": _profile_name(base.backend),
        "randomized": base.randomize is not None,
        "physics": info.get("physics") or {},
    }


def record_episodes(
    env: Any,
    policy: RecordingPolicy,
    steps: int,
    *,
    seed: int,
    progress: Callable[[int], Any] | None = None,
) -> Iterator[tuple[EpisodeRecord, int, dict[str, Any]]]:
    """Play ``policy`` on ``env`` for ``steps`` actions in whole episodes, the last one
    truncated at the budget; yields ``(record, reset seed, episode metadata)`` per episode.
    Reset seeds are drawn from ``seed``; ``progress(1)`` is called after every action."""
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    rng = np.random.default_rng(seed)
    done = 0
    while done < steps:
        episode_seed = int(rng.integers(SEED_BOUND))
        obs, info = env.reset(seed=episode_seed)
        policy.reset()
        meta = _episode_meta(env, policy, info)
        rec = EpisodeRecord(obs, step_info(env, info))
        total = 0.0
        while True:
            action = policy.act(obs, info)
            obs, reward, terminated, truncated, info = env.step(action)
            done += 1
            total += float(reward)
            truncated = bool(truncated) or (done >= steps and not terminated)
            rec.add(action, obs, float(reward), terminated, truncated, step_info(env, info))
            if progress is not None:
                progress(1)
            if terminated or truncated:
                break
        yield rec, episode_seed, {**meta, "return": total, "length": len(rec)}


def record(
    dataset_id: str,
    env: Any,
    policy: RecordingPolicy,
    steps: int,
    *,
    seed: int,
    force: bool = False,
    progress: Callable[[int], Any] | None = None,
) -> Any:
    """Record ``steps`` actions of ``policy`` on ``env`` (made by ``gym.make``) as Minari
    dataset ``dataset_id``; returns the :class:`minari.MinariDataset`."""
    base = env.unwrapped
    profile = getattr(base.backend, "sensor_profile", None)
    spec = env.spec
    metadata = {
        "version": __version__,
        "layout": LAYOUT_VERSION,
        "env_id": spec.id if spec is not None else type(base).__name__,
        "env_kwargs": dict(spec.kwargs) if spec is not None else {},
        "max_episode_steps": spec.max_episode_steps if spec is not None else None,
        "policy": {"name": policy.name, **policy.describe()},
        "sensor_profile": dataclasses.asdict(profile) if profile is not None else None,
        "randomize": base.randomize.to_dict() if base.randomize is not None else None,
        "seed": seed,
        "steps": steps,
    }
    what = f"skill {base.skill}" if hasattr(base, "skill") else "the orientation task"
    description = (
        f"{steps} actions of the {policy.name} policy on {what} (dexgrip {__version__}); "
        "infos hold the sensors' readings and the simulator's ground truth"
    )
    episodes = record_episodes(env, policy, steps, seed=seed, progress=progress)
    return write_dataset(
        dataset_id, episodes, env=env, metadata=metadata, description=description, force=force
    )
