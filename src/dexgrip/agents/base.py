"""The agent protocol shared by every dexgrip learner, and a base class that implements it.

Protocol (what :func:`dexgrip.training.train` calls)::

    action = agent.start(obs)                  # begin an episode, returns the first action
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        action = agent.step(reward, obs, terminated, truncated)   # learn; next action or None
        if action is None:                     # the episode ended (terminated or truncated)
            break

    agent.act(obs, greedy=True)                # pure policy query, never learns
    agent.save(path); type(agent).load(path); load_agent(path)
    agent.memory_bytes()                       # bytes the learned parameters hold

``step`` returns ``None`` exactly when ``terminated or truncated``. On termination the target
does not bootstrap; on truncation (time limit) it does, from ``next_obs``. Either way the
episode's transient state (eligibility traces) is cleared and :attr:`BaseAgent.episodes` grows
by one. Schedules for ``alpha`` and ``epsilon`` are evaluated at ``start`` with the number of
completed episodes.

Subclasses implement ``act``, ``_start``, ``_step``, ``_clear_episode``, ``memory_bytes``,
``hyperparameters`` and the array hooks ``_arrays`` / ``_load_arrays`` and set ``algorithm``.
They are registered by that name so :func:`load_agent` can rebuild them from a file (the file
also records the class's module, which ``load_agent`` imports if the name is not registered
yet; only modules under ``dexgrip.agents.`` are imported).
"""

from __future__ import annotations

import abc
import importlib
import os
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np
from gymnasium import spaces

from dexgrip.agents.persistence import (
    AgentFileError,
    check_spaces,
    read_agent_file,
    write_agent_file,
)
from dexgrip.agents.schedules import (
    Schedule,
    as_schedule,
    check_unit_interval,
    schedule_from_dict,
)
from dexgrip.agents.spaces import check_action_space, space_from_dict, space_to_dict

__all__ = ["AGENTS", "Agent", "BaseAgent", "load_agent"]

AGENTS: dict[str, type[BaseAgent]] = {}
"""Registry: algorithm name -> agent class (filled by ``BaseAgent.__init_subclass__``)."""

A = TypeVar("A", bound="BaseAgent")


@runtime_checkable
class Agent(Protocol):
    """What the training loop needs from an agent."""

    observation_space: spaces.Space
    action_space: spaces.Space

    def act(self, obs: Any, greedy: bool = False) -> int: ...

    def start(self, obs: Any) -> int: ...

    def step(
        self, reward: float, next_obs: Any, terminated: bool, truncated: bool
    ) -> int | None: ...

    def memory_bytes(self) -> int: ...

    def save(self, path: str | os.PathLike[str]) -> Path: ...


def _encode(value: Any) -> Any:
    """JSON form of a hyper-parameter (schedules become ``{"schedule": {...}}``)."""
    if isinstance(value, Schedule) and hasattr(value, "to_dict"):
        return {"schedule": value.to_dict()}
    if isinstance(value, np.generic):
        return value.item()
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict) and set(value) == {"schedule"}:
        return schedule_from_dict(value["schedule"])
    return value


class BaseAgent(abc.ABC):
    """Common machinery: argument checks, schedules, seeded RNG, episode bookkeeping, files.

    Args:
        observation_space: the env's observation space (subclasses decide which they support).
        action_space: a ``gymnasium.spaces.Discrete``; anything else is a ``TypeError``.
        alpha: step size in [0, 1], a float or a :mod:`~dexgrip.agents.schedules` schedule.
        gamma: discount factor in [0, 1].
        epsilon: exploration rate of the epsilon-greedy behaviour policy in [0, 1], float or
            schedule.
        seed: seed of the agent's own ``np.random.Generator`` (PCG64); ``None`` = fresh entropy.

    Attributes:
        labels: string labels saved with the agent and read back (e.g. ``{"skill": "lift"}``,
            what a trainer learned it for); the agent itself never reads them.
    """

    algorithm: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("algorithm"):
            AGENTS[cls.algorithm] = cls

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        alpha: float | Schedule,
        gamma: float,
        epsilon: float | Schedule,
        seed: int | None = None,
    ) -> None:
        self.observation_space = observation_space
        self.action_space = action_space
        self.n_actions = check_action_space(action_space)
        self.alpha_schedule = as_schedule(alpha, "alpha")
        self.epsilon_schedule = as_schedule(epsilon, "epsilon")
        self.gamma = check_unit_interval("gamma", gamma)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.episodes = 0
        self.total_steps = 0
        self.alpha = self.alpha_schedule(0)
        self.epsilon = self.epsilon_schedule(0)
        self._in_episode = False
        self.labels: dict[str, str] = {}

    # --- protocol -------------------------------------------------------------------------
    @abc.abstractmethod
    def act(self, obs: Any, greedy: bool = False) -> int:
        """Action for ``obs``: greedy, or epsilon-greedy with the current epsilon. No learning."""

    def start(self, obs: Any) -> int:
        """Begin an episode at ``obs`` and return its first (behaviour) action.

        Calling ``start`` inside a running episode abandons it (traces cleared, not counted).
        """
        if self._in_episode:
            self._clear_episode()
        self.alpha = self.alpha_schedule(self.episodes)
        self.epsilon = self.epsilon_schedule(self.episodes)
        self._in_episode = True
        return self._start(obs)

    def step(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> int | None:
        """Learn from the transition that the last action caused; next action or ``None``."""
        if not self._in_episode:
            raise RuntimeError("step() called outside an episode; call start(obs) first")
        r = float(reward)
        if not np.isfinite(r):
            raise ValueError(
                f"reward {reward!r} is not finite; nothing was learned from this step (check "
                "the env's reward terms)"
            )
        self.total_steps += 1
        done = bool(terminated) or bool(truncated)
        action = self._step(r, next_obs, bool(terminated), done)
        if done:
            self._clear_episode()
            self._in_episode = False
            self.episodes += 1
            return None
        return action

    @abc.abstractmethod
    def memory_bytes(self) -> int:
        """Bytes held by the learned parameters (tables, weights, index structures)."""

    # --- subclass hooks ---------------------------------------------------------------------
    @abc.abstractmethod
    def _start(self, obs: Any) -> int: ...

    @abc.abstractmethod
    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        """Update from ``(reward, next_obs)``; return the next action unless ``done``."""

    @abc.abstractmethod
    def _clear_episode(self) -> None:
        """Forget per-episode state (eligibility traces)."""

    def hyperparameters(self) -> dict[str, Any]:
        """Constructor keyword arguments (besides the spaces) that rebuild this agent."""
        return {
            "alpha": self.alpha_schedule,
            "gamma": self.gamma,
            "epsilon": self.epsilon_schedule,
            "seed": self.seed,
        }

    @abc.abstractmethod
    def _arrays(self) -> dict[str, np.ndarray]:
        """Learned parameters as named arrays (for :meth:`save`)."""

    @abc.abstractmethod
    def _load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`_arrays`; raise ``ValueError`` for inconsistent arrays."""

    # --- files ----------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the agent to ``path`` (``.npz`` + JSON metadata, atomic); returns the path."""
        if self._in_episode:
            raise RuntimeError("save() inside an episode; finish it first (traces are not saved)")
        meta = {
            "algorithm": self.algorithm,
            "module": type(self).__module__,
            "hyperparameters": {k: _encode(v) for k, v in self.hyperparameters().items()},
            "observation_space": space_to_dict(self.observation_space),
            "action_space": space_to_dict(self.action_space),
            "labels": {str(k): str(v) for k, v in self.labels.items()},
            "state": {
                "episodes": self.episodes,
                "total_steps": self.total_steps,
                "rng": self.rng.bit_generator.state,
            },
        }
        return write_agent_file(path, self._arrays(), meta)

    @classmethod
    def load(
        cls: type[A],
        path: str | os.PathLike[str],
        *,
        observation_space: spaces.Space | None = None,
        action_space: spaces.Space | None = None,
    ) -> A:
        """Rebuild an agent saved by :meth:`save`.

        Given spaces are checked against the file's (``SpaceMismatchError`` if they differ).
        """
        arrays, meta = read_agent_file(path, algorithm=cls.algorithm or None)
        return cls._from_file(path, arrays, meta, observation_space, action_space)

    @classmethod
    def _from_file(
        cls: type[A],
        path: str | os.PathLike[str],
        arrays: dict[str, np.ndarray],
        meta: dict[str, Any],
        observation_space: spaces.Space | None,
        action_space: spaces.Space | None,
    ) -> A:
        check_spaces(
            path,
            meta,
            None if observation_space is None else space_to_dict(observation_space),
            None if action_space is None else space_to_dict(action_space),
        )
        try:
            obs_space = space_from_dict(meta["observation_space"])
            act_space = space_from_dict(meta["action_space"])
            hyper = {k: _decode(v) for k, v in meta["hyperparameters"].items()}
            agent = cls(obs_space, act_space, **hyper)
            agent._load_arrays(arrays)
            state = meta["state"]
            agent.episodes = int(state["episodes"])
            agent.total_steps = int(state["total_steps"])
            agent.rng.bit_generator.state = state["rng"]
            labels = meta.get("labels", {})  # files written before labels existed have none
            if not all(isinstance(v, str) for v in labels.values()):
                raise ValueError(f"labels must be strings, got {labels}")
            agent.labels = dict(labels)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise AgentFileError(f"{path}: inconsistent agent file ({exc})") from exc
        agent.alpha = agent.alpha_schedule(agent.episodes)
        agent.epsilon = agent.epsilon_schedule(agent.episodes)
        return agent


def load_agent(
    path: str | os.PathLike[str],
    *,
    observation_space: spaces.Space | None = None,
    action_space: spaces.Space | None = None,
) -> BaseAgent:
    """Load any registered agent from ``path``, dispatching on the file's ``algorithm``."""
    # here, not at the top: dexgrip.agents imports this module first (an import cycle)
    import dexgrip.agents  # noqa: F401  (registers the built-in agents)

    arrays, meta = read_agent_file(path)
    module = meta.get("module")
    if meta["algorithm"] not in AGENTS and isinstance(module, str):
        # the class registers itself when its module is imported; only dexgrip's own modules
        if module.startswith("dexgrip.agents.") and module.replace(".", "").isidentifier():
            try:
                importlib.import_module(module)
            except ImportError:
                pass
    cls = AGENTS.get(meta["algorithm"])
    if cls is None:
        raise AgentFileError(
            f"{path}: unknown algorithm {meta['algorithm']!r}; known: {sorted(AGENTS)}"
        )
    return cls._from_file(path, arrays, meta, observation_space, action_space)
