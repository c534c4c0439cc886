"""Warm starts of the continuous-state agents of Fig. 6 from the hand-coded gait.

The tabular agents are seeded by the skill trainer's
:func:`dexgrip.training.demonstrations.seed_from_demonstrations`. Its counterparts for the agents
over features, with the same rollouts and the same update rule:

- :func:`gait_rollouts`: ``episodes`` rollouts of
  :class:`~dexgrip.envs.scripted.HandCodedSkill` on an env (its start distribution and
  reward), each as LSPI :class:`~dexgrip.agents.Samples`;
- :func:`seed_linear_from_demonstrations`: replays them ``sweeps`` times, each rollout
  backwards, with one-step Q-learning updates of a linear agent's weights. Each update moves
  ``Q(s, a)`` a fraction ``alpha`` of the way to its target ``r + gamma max_a' Q(s', a')``
  (the step is divided by ``|phi(s)|^2``), as the tabular replay moves a table entry;
- LSPI is warm-started by fitting it to the rollouts (``LSPI.fit`` on :func:`concatenate`),
  so its first episodes follow the fitted policy; its online refits then use its own
  transitions only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dexgrip.agents import LinearAgent, Samples
from dexgrip.envs.scripted import HandCodedSkill

__all__ = ["concatenate", "gait_rollouts", "seed_linear_from_demonstrations"]


def gait_rollouts(env: Any, skill: str, episodes: int, *, seed: int) -> list[Samples]:
    """``episodes`` rollouts of the hand-coded gait of ``skill`` on ``env`` (first reset
    seeded with ``seed``), each until it ends or is truncated; one :class:`Samples` each."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    policy = HandCodedSkill(skill)
    rollouts = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        policy.reset()
        steps: list[tuple[np.ndarray, int, float, np.ndarray, bool]] = []
        while True:
            a = policy.act(obs)
            nxt, r, term, trunc, _ = env.step(a)
            steps.append((_flat(obs), a, float(r), _flat(nxt), bool(term)))
            obs = nxt
            if term or trunc:
                break
        rollouts.append(Samples.from_transitions(steps))
    return rollouts


def concatenate(rollouts: list[Samples]) -> Samples:
    """All transitions of ``rollouts`` as one :class:`Samples` (for ``LSPI.fit``)."""
    return Samples(
        obs=np.concatenate([r.obs for r in rollouts]),
        actions=np.concatenate([r.actions for r in rollouts]),
        rewards=np.concatenate([r.rewards for r in rollouts]),
        next_obs=np.concatenate([r.next_obs for r in rollouts]),
        terminated=np.concatenate([r.terminated for r in rollouts]),
    )


def _flat(obs: Any) -> np.ndarray:
    return np.asarray(obs, dtype=np.float64).reshape(-1)


def seed_linear_from_demonstrations(
    agent: LinearAgent, rollouts: list[Samples], *, sweeps: int = 3, alpha: float = 0.5
) -> int:
    """Write the demonstrated gait into a linear agent's weights (module docstring).

    Returns the number of updates made (``sweeps`` times the transitions).
    """
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must lie in (0, 1], got {alpha}")
    w, g = agent.weights, agent.gamma
    updates = 0
    for _ in range(sweeps):
        for roll in rollouts:
            for k in range(len(roll) - 1, -1, -1):
                idx, val = agent.features.sparse(roll.obs[k])
                a = int(roll.actions[k])
                end = bool(roll.terminated[k])
                nxt = 0.0 if end else float(agent.q_values(roll.next_obs[k]).max())
                delta = float(roll.rewards[k]) + g * nxt - float(w[a, idx] @ val)
                np.add.at(w[a], idx, alpha * delta * val / float(val @ val))
                updates += 1
    return updates
