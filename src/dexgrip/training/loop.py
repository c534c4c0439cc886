"""Episode loops: :func:`train` (behaviour policy, learning) and :func:`evaluate` (greedy).

Both work with any agent that follows :class:`dexgrip.agents.base.Agent` and any Gymnasium env.
The env is seeded once, at the first reset (``env.reset(seed=seed)``); later resets continue
its random stream, so a run is reproducible from ``seed`` plus the agent's own seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "EpisodeStats",
    "Episodes",
    "evaluate",
    "reward_per_step_blocks",
    "run_episode",
    "train",
]


@dataclass(frozen=True)
class EpisodeStats:
    """One finished episode, as passed to a ``train`` callback."""

    episode: int
    """Index of the episode in this call, from 0."""
    return_: float
    """Undiscounted sum of rewards."""
    length: int
    """Number of env steps."""
    terminated: bool
    """True if the episode ended in a terminal state, False if it was truncated."""


@dataclass(frozen=True)
class Episodes:
    """Per-episode results of :func:`train` or :func:`evaluate` (numpy arrays, one per episode).

    ``reward_per_step = returns / lengths`` is the paper's metric (reward per step).
    """

    returns: np.ndarray
    lengths: np.ndarray
    reward_per_step: np.ndarray

    def __len__(self) -> int:
        return int(self.returns.size)

    @classmethod
    def from_lists(cls, returns: list[float], lengths: list[int]) -> Episodes:
        r = np.asarray(returns, dtype=np.float64)
        n = np.asarray(lengths, dtype=np.int64)
        rps = np.divide(r, n, out=np.zeros_like(r), where=n > 0)
        return cls(returns=r, lengths=n, reward_per_step=rps)


def run_episode(
    env: Any,
    agent: Any,
    *,
    learn: bool,
    seed: int | None = None,
    max_steps: int | None = None,
) -> tuple[float, int, bool]:
    """One episode; returns ``(return, length, terminated)``.

    With ``learn`` the agent's ``start``/``step`` hooks run (behaviour policy, updates); without
    it only ``act(obs, greedy=True)``, after the policy's ``reset()`` if it has one (a gait
    counts its steps from each episode's start). ``max_steps`` truncates the episode (the agent
    sees ``truncated=True``), for envs without a time limit.
    """
    obs, _ = env.reset(seed=seed)
    if not learn and callable(getattr(agent, "reset", None)):
        agent.reset()
    total = 0.0
    steps = 0
    action = agent.start(obs) if learn else agent.act(obs, greedy=True)
    while True:
        obs, reward, terminated, truncated, _ = env.step(action)
        steps += 1
        total += float(reward)
        if max_steps is not None and steps >= max_steps:
            truncated = True
        if learn:
            action = agent.step(reward, obs, terminated, truncated)
        elif not (terminated or truncated):
            action = agent.act(obs, greedy=True)
        if terminated or truncated:
            return total, steps, bool(terminated)


def train(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    callback: Callable[[EpisodeStats], bool | None] | None = None,
    max_steps: int | None = None,
) -> Episodes:
    """Train ``agent`` on ``env`` for ``episodes`` episodes with its behaviour policy.

    ``callback(stats)`` runs after every episode; returning ``False`` stops training early (the
    results then hold the episodes run so far). Returns per-episode :class:`Episodes`.
    """
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    returns: list[float] = []
    lengths: list[int] = []
    for i in range(episodes):
        ret, length, term = run_episode(
            env, agent, learn=True, seed=seed if i == 0 else None, max_steps=max_steps
        )
        returns.append(ret)
        lengths.append(length)
        if callback is not None and callback(EpisodeStats(i, ret, length, term)) is False:
            break
    return Episodes.from_lists(returns, lengths)


def evaluate(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    max_steps: int | None = None,
) -> Episodes:
    """Run the agent's greedy policy for ``episodes`` episodes without learning."""
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    returns: list[float] = []
    lengths: list[int] = []
    for i in range(episodes):
        ret, length, _ = run_episode(
            env, agent, learn=False, seed=seed if i == 0 else None, max_steps=max_steps
        )
        returns.append(ret)
        lengths.append(length)
    return Episodes.from_lists(returns, lengths)


def reward_per_step_blocks(
    returns: np.ndarray, lengths: np.ndarray, block: int = 25, *, partial: bool = False
) -> np.ndarray:
    """The paper's curve: per-episode reward per step, averaged over blocks of ``block`` episodes.

    Element ``k`` is the mean of ``returns[i] / lengths[i]`` over episodes
    ``k * block .. (k + 1) * block - 1``. An incomplete last block is dropped unless ``partial``.
    """
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    r = np.asarray(returns, dtype=np.float64)
    n = np.asarray(lengths, dtype=np.float64)
    if r.shape != n.shape or r.ndim != 1:
        raise ValueError(f"returns {r.shape} and lengths {n.shape} must be equal 1-D shapes")
    rps = np.divide(r, n, out=np.zeros_like(r), where=n > 0)
    full = rps.size // block
    out = rps[: full * block].reshape(full, block).mean(axis=1)
    if partial and rps.size > full * block:
        out = np.append(out, rps[full * block :].mean())
    return out
