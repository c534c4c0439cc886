"""Checks of the greedy high-level policy during training, and ``robust_after``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from dexgrip.agents.smdp import SMDPQLearning
from dexgrip.hierarchy.options import OptionSet
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.training.hierarchical import check_greedy, robust_after, run_orient_episode


class ScriptedOutcomes(gym.Env):
    """One-step episodes whose success follows ``outcomes``; counts resets per seed."""

    observation_space = gym.spaces.Discrete(1)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, outcomes: list[bool]) -> None:
        self.outcomes = outcomes
        self.episode = 0
        self.seeds: list[int | None] = []

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[int, dict]:
        self.seeds.append(seed)
        if seed is not None:
            self.episode = 0
        return 0, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        success = self.outcomes[self.episode]
        self.episode += 1
        return 0, -1.0, True, False, {"success": success, "low_level_steps": 1, "drops": 0}


class CountingAgent:
    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)
        self.calls = 0

    def act(self, obs: Any, greedy: bool = False) -> int:
        self.calls += 1
        return int(self.rng.integers(2))


def test_a_check_stops_once_the_threshold_is_out_of_reach() -> None:
    env = ScriptedOutcomes([True, False, True, False, True] + [True] * 15)
    agent = CountingAgent()
    state = agent.rng.bit_generator.state
    assert check_greedy(env, agent, 20, seed=7) == (2, 4, 1.0)  # 2 failures > the 1 allowed
    assert env.seeds == [7, None, None, None]  # the same starts every check
    assert agent.calls == 0 and agent.rng.bit_generator.state == state  # a copy acted


def test_a_passing_check_runs_every_start() -> None:
    env = ScriptedOutcomes([True] * 9 + [False] + [True] * 10)
    assert check_greedy(env, CountingAgent(), 20, seed=0) == (19, 20, 1.0)
    assert check_greedy(env, CountingAgent(), 10, seed=0, min_success=0.5) == (9, 10, 1.0)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        check_greedy(env, CountingAgent(), 0, seed=0)


@pytest.mark.parametrize(
    ("checks", "expected"),
    [
        ([], None),
        ([(2, 20, 20)], 2),
        ([(2, 1, 3), (4, 20, 20), (6, 19, 20), (8, 20, 20)], 4),
        ([(2, 20, 20), (4, 18, 20), (6, 20, 20), (8, 20, 20)], 6),  # a relapse resets it
        ([(2, 20, 20), (4, 20, 20), (6, 0, 2)], None),  # the last check failed
    ],
)
def test_robust_after_is_the_start_of_the_last_passing_run(
    checks: list[tuple[int, int, int]], expected: int | None
) -> None:
    assert robust_after(checks, 20) == expected


def test_robust_after_threshold() -> None:
    assert robust_after([(5, 10, 20)], 20, min_success=0.5) == 5
    assert robust_after([(5, 9, 20)], 20, min_success=0.5) is None


class NeverEnding(ScriptedOutcomes):
    """An env without a time limit that never reaches the goal."""

    def __init__(self) -> None:
        super().__init__([])

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        info = {"success": False, "low_level_steps": 1, "drops": 0, "duration": 1}
        return 0, -1.0, False, False, info


def test_an_episode_without_a_time_limit_is_cut_at_max_steps() -> None:
    env = NeverEnding()
    ret, steps, info = run_orient_episode(env, CountingAgent(), learn=False, max_steps=7)
    assert (ret, steps, info["success"]) == (-7.0, 7, False)
    space = gym.spaces.Discrete(1), gym.spaces.Discrete(2)
    agent = SMDPQLearning(*space, alpha=0.5, gamma=1.0, epsilon=0.0, seed=0)
    _, steps, _ = run_orient_episode(env, agent, learn=True, max_steps=5)
    assert steps == 5 and agent.q_values(0).max() < 0  # learned from the truncated episode
    with pytest.raises(ValueError, match="max_steps must be >= 1"):
        run_orient_episode(env, agent, learn=False, max_steps=0)


def test_the_rule_policy_passes_a_check_on_the_gripper() -> None:
    env = gym.make("dexgrip/Orient-v0", options=OptionSet.hand_coded())
    try:
        successes, attempts, low_level = check_greedy(env, QuadrantRulePolicy(), 4, seed=3)
        assert (successes, attempts) == (4, 4) and 30 <= low_level <= 120
    finally:
        env.close()


@pytest.mark.parametrize(
    ("changes", "stable", "last"),
    [
        ([1, 1, 0, 1] + [0] * 10, 4, 4),  # held from episode 4 on for 10 episodes
        ([1] + [0] * 10 + [1, 0], 1, 12),  # a late flip: stable after 1, last change 12
        ([1, 0, 0, 1] * 5, None, 20),  # never 10 episodes without a change
        ([0] * 5, None, 0),  # too few episodes to tell
    ],
)
def test_stable_after_and_last_change(changes: list[int], stable: int | None, last: int) -> None:
    from dexgrip.training.hierarchical import OrientEpisodes

    episodes = OrientEpisodes.from_rows([[1, 8, 0, True, -8.0, c] for c in changes])
    assert episodes.stable_after == stable
    assert episodes.last_change == last


class LeftEnd(gym.Env):
    """States 0..4; every episode starts in 1, where only action 0 (left) can start, and
    ends there for -1."""

    observation_space = gym.spaces.Discrete(5)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        return 1, {"action_mask": np.array([1, 0])}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        assert action == 0
        info = {"success": True, "low_level_steps": 1, "drops": 0, "duration": 1}
        return 0, -1.0, True, False, {**info, "action_mask": np.array([1, 1])}


@pytest.mark.parametrize(("mirrored", "changes"), [(False, 0), (True, 1)])
def test_greedy_changes_count_the_images_a_symmetric_agent_learns(
    mirrored: bool, changes: int
) -> None:
    """Only state 1 is visited, but with the mirror s -> 4 - s the tries there also set the
    greedy action of state 3 (from none to the mirror of action 0): that change counts."""
    from dexgrip.agents.smdp import SMDPDynaQ, Symmetry
    from dexgrip.training.hierarchical import train_orient

    env = LeftEnd()
    mirror = Symmetry(states=np.array([4, 3, 2, 1, 0]), actions=np.array([1, 0]))
    agent = SMDPDynaQ(
        env.observation_space,
        env.action_space,
        alpha=0.5,
        gamma=1.0,
        epsilon=0.0,
        seed=0,
        symmetries=(mirror,) if mirrored else (),
    )
    episodes = train_orient(env, agent, 1, seed=0)
    assert (agent.greedy_values(3)[1] == -1.0) if mirrored else agent.greedy_values(3).max() < -1e8
    assert episodes.greedy_changes.tolist() == [changes]


def test_episode_rows_of_an_older_checkpoint_score_no_truth() -> None:
    """Rows without the true-success column (checkpoints from before it) mix with new ones."""
    from dexgrip.training.hierarchical import OrientEpisodes

    old, new = [3, 30, 0, True, -3.0, 1], [4, 40, 1, False, -4.0, 0, False]
    episodes = OrientEpisodes.from_rows([old, new])
    assert episodes.rows() == [[*old, None], new]
    assert episodes.true_success_rate == 0.0  # only the scored episode counts
    assert OrientEpisodes.from_rows([old]).true_success_rate is None
