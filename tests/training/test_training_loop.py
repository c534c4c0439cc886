"""train / evaluate loops and the paper's reward-per-step curve."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from dexgrip.agents import QLearning, SarsaLambda
from dexgrip.training import Episodes, EpisodeStats, evaluate, reward_per_step_blocks, train


def make_agent(env: gym.Env, seed: int = 0) -> SarsaLambda:
    return SarsaLambda(
        env.observation_space,
        env.action_space,
        alpha=0.3,
        gamma=0.95,
        epsilon=0.2,
        lam=0.8,
        seed=seed,
    )


def test_train_returns_per_episode_arrays() -> None:
    env = gym.make("FrozenLake-v1", max_episode_steps=30)
    res = train(env, make_agent(env), 50, seed=0)
    assert isinstance(res, Episodes) and len(res) == 50
    assert res.returns.dtype == np.float64 and res.lengths.dtype == np.int64
    assert res.returns.shape == res.lengths.shape == res.reward_per_step.shape == (50,)
    assert (res.lengths >= 1).all() and (res.lengths <= 30).all()
    np.testing.assert_array_equal(res.reward_per_step, res.returns / res.lengths)


def test_train_is_reproducible_from_seeds() -> None:
    env = gym.make("FrozenLake-v1")
    a = train(env, make_agent(env, 1), 40, seed=5)
    b = train(env, make_agent(env, 1), 40, seed=5)
    c = train(env, make_agent(env, 1), 40, seed=6)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(a.lengths, c.lengths)


def test_callback_sees_every_episode_and_can_stop() -> None:
    env = gym.make("FrozenLake-v1")
    seen: list[EpisodeStats] = []

    def cb(stats: EpisodeStats) -> bool:
        seen.append(stats)
        return stats.episode < 6

    res = train(env, make_agent(env), 100, seed=0, callback=cb)
    assert len(res) == 7 and [s.episode for s in seen] == list(range(7))
    assert [s.length for s in seen] == res.lengths.tolist()
    assert [s.return_ for s in seen] == res.returns.tolist()
    assert all(s.terminated for s in seen)  # no time limit hit on 4x4 FrozenLake this quickly


def test_evaluate_is_greedy_and_does_not_learn() -> None:
    env = gym.make("FrozenLake-v1", is_slippery=False)
    agent = QLearning(
        env.observation_space, env.action_space, alpha=0.5, gamma=0.9, epsilon=0.3, seed=0
    )
    train(env, agent, 200, seed=0)
    before, episodes = agent.table.to_array(), agent.episodes
    ev = evaluate(env, agent, 10, seed=1)
    np.testing.assert_array_equal(agent.table.to_array(), before)
    assert agent.episodes == episodes
    assert ev.returns.tolist() == [1.0] * 10 and ev.lengths.tolist() == [6] * 10


def test_max_steps_truncates_and_agent_sees_it() -> None:
    env = gym.make("CliffWalking-v1")  # no time limit of its own
    agent = make_agent(env)
    res = train(env, agent, 3, seed=0, max_steps=7)
    assert res.lengths.tolist() == [7, 7, 7]
    assert agent.episodes == 3 and len(agent.traces) == 0
    ev = evaluate(env, agent, 2, seed=0, max_steps=5)
    assert ev.lengths.tolist() == [5, 5]


def test_negative_episodes_rejected() -> None:
    env = gym.make("FrozenLake-v1")
    with pytest.raises(ValueError, match="episodes"):
        train(env, make_agent(env), -1, seed=0)
    assert len(train(env, make_agent(env), 0, seed=0)) == 0


def test_reward_per_step_blocks_hand_values() -> None:
    returns = np.array([-4.0, 2.0, 3.0, 10.0, 1.0])
    lengths = np.array([4, 2, 1, 5, 2])
    # per-episode reward per step: -1, 1, 3, 2, 0.5
    np.testing.assert_allclose(reward_per_step_blocks(returns, lengths, 2), [0.0, 2.5])
    np.testing.assert_allclose(
        reward_per_step_blocks(returns, lengths, 2, partial=True), [0.0, 2.5, 0.5]
    )
    assert reward_per_step_blocks(returns, lengths).size == 0  # default block 25
    r = np.arange(50.0)
    np.testing.assert_allclose(reward_per_step_blocks(r, np.ones(50)), [12.0, 37.0])
    with pytest.raises(ValueError, match="block"):
        reward_per_step_blocks(returns, lengths, 0)
    with pytest.raises(ValueError, match="shape"):
        reward_per_step_blocks(returns, lengths[:3])


def test_evaluate_restarts_a_stateful_policy_at_every_episode() -> None:
    """A gait counts its steps: each evaluation episode must play it from its first action."""
    from dexgrip.envs.scripted import HandCodedSkill
    from dexgrip.envs.skill_env import SkillEnv

    env = SkillEnv("rotate_right")
    gait = HandCodedSkill("rotate_right")
    first = gait.script.action(0)
    seen: list[int] = []

    class Recording:
        def reset(self) -> None:
            gait.reset()

        def act(self, obs: object, greedy: bool = True) -> int:
            action = gait.act(obs)
            seen.append(action)
            return action

    res = evaluate(env, Recording(), 3, seed=0, max_steps=5)  # 5 actions: not a whole cycle
    env.close()
    assert list(res.lengths) == [5, 5, 5]
    assert seen[0::5] == [first] * 3  # each episode starts the gait afresh
