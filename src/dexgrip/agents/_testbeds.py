"""Tiny Gymnasium test beds for the agents (not registered; construct them directly).

:class:`ChainWalk` is the chain walk of Lagoudakis & Parr (2003), section 9.1: ``n`` states in
a row, actions left/right that succeed with probability ``p_success`` and move the other way
otherwise (the ends bounce back), reward 1 in the reward states. The 20-state chain rewards its
two ends (the optimal policy walks to the nearer end); the 4-state chain rewards states 2 and 3
(1-based; optimal policy R R L L). It is a continuing task, truncated after ``max_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["ChainWalk"]

LEFT, RIGHT = 0, 1


class ChainWalk(gym.Env[np.ndarray, np.int64]):
    """Chain walk with a ``Box(0, n - 1, (1,))`` observation (the 0-based state index).

    Args:
        n_states: chain length.
        reward_states: 0-based states that give reward 1 (``None``: both ends, or states 1
            and 2 on the 4-state chain as in the paper).
        p_success: probability that the chosen direction is taken.
        max_steps: episode truncation.

    Reward ``r(s)`` is paid for the state the step starts in.
    """

    # not a ClassVar: gymnasium.Env declares metadata an instance variable
    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        n_states: int = 20,
        reward_states: Sequence[int] | None = None,
        p_success: float = 0.9,
        max_steps: int = 50,
    ) -> None:
        if n_states < 2:
            raise ValueError(f"n_states must be >= 2, got {n_states}")
        self.n_states = int(n_states)
        if reward_states is None:
            reward_states = (1, 2) if n_states == 4 else (0, n_states - 1)
        self.rewards = np.zeros(self.n_states)
        self.rewards[list(reward_states)] = 1.0
        self.p_success = float(p_success)
        self.max_steps = int(max_steps)
        self.observation_space = spaces.Box(0.0, n_states - 1.0, shape=(1,), dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._s = 0
        self._t = 0

    def transition_matrix(self) -> np.ndarray:
        """``P[a, s, s']`` of the chain."""
        n = self.n_states
        p = np.zeros((2, n, n))
        for s in range(n):
            left, right = max(s - 1, 0), min(s + 1, n - 1)
            p[LEFT, s, left] += self.p_success
            p[LEFT, s, right] += 1.0 - self.p_success
            p[RIGHT, s, right] += self.p_success
            p[RIGHT, s, left] += 1.0 - self.p_success
        return p

    def optimal_q(self, gamma: float, iterations: int = 2000) -> np.ndarray:
        """Optimal ``Q[s, a]`` by value iteration on the known model."""
        p = self.transition_matrix()
        q = np.zeros((self.n_states, 2))
        for _ in range(iterations):
            v = q.max(axis=1)
            q = self.rewards[:, None] + gamma * np.einsum("asn,n->sa", p, v)
        return q

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._s = int(self.np_random.integers(self.n_states))
        self._t = 0
        return self._obs(), {}

    def step(
        self, action: int | np.integer
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}")
        reward = float(self.rewards[self._s])
        direction = -1 if action == LEFT else 1
        if self.np_random.random() >= self.p_success:
            direction = -direction
        self._s = int(np.clip(self._s + direction, 0, self.n_states - 1))
        self._t += 1
        return self._obs(), reward, False, self._t >= self.max_steps, {}

    def _obs(self) -> np.ndarray:
        return np.array([float(self._s)])
