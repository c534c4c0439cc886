"""SMDP agents: durations, action masks, model-based planning, files (issue 6)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from dexgrip.agents import load_agent
from dexgrip.agents.smdp import SMDPDynaQ, SMDPQLearning, Symmetry


class Corridor(gym.Env):
    """States 0..4 in a row; action 1 moves right, 0 left, 2 is forbidden (masked); goal at 4."""

    observation_space = gym.spaces.Discrete(5)
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = 0
        return self.s, {"action_mask": np.array([1, 1, 0]), "duration": 1}

    def step(self, action):
        assert action != 2, "a masked action was chosen"
        self.s = max(0, self.s + (1 if action == 1 else -1))
        done = self.s == 4
        return self.s, -1.0, done, False, {"action_mask": np.array([1, 1, 0]), "duration": 2}


def run_episode(agent: SMDPQLearning, env: Corridor, seed: int | None = None) -> int:
    obs, info = env.reset(seed=seed)
    action = agent.start(obs, action_mask=info["action_mask"])
    steps = 0
    while action is not None and steps < 200:
        obs, r, term, trunc, info = env.step(action)
        steps += 1
        action = agent.step(
            r, obs, term, trunc, duration=info["duration"], action_mask=info["action_mask"]
        )
    return steps


@pytest.mark.parametrize("cls", [SMDPQLearning, SMDPDynaQ])
def test_masked_actions_are_never_chosen_and_the_corridor_is_learned(cls: type) -> None:
    env = Corridor()
    agent = cls(env.observation_space, env.action_space, alpha=0.5, gamma=1.0, epsilon=0.1, seed=0)
    lengths = [run_episode(agent, env, seed=0 if i == 0 else None) for i in range(30)]
    assert all(agent.act(s, greedy=True, action_mask=np.array([1, 1, 0])) == 1 for s in range(4))
    assert np.mean(lengths[-5:]) < 6


def test_dyna_plans_to_the_optimal_values_of_its_model() -> None:
    env = Corridor()
    agent = SMDPDynaQ(
        env.observation_space,
        env.action_space,
        alpha=0.5,
        gamma=0.5,
        epsilon=0.0,
        seed=0,
        known_after=1,
    )
    for i in range(20):
        run_episode(agent, env, seed=0 if i == 0 else None)
    # deterministic corridor, discount 0.5 per step, duration 2 per action: Q(3, right) = -1,
    # Q(2, right) = -1 + 0.25 * -1, ...
    expected = -1.0
    for s in (3, 2, 1):
        assert agent.q_values(s)[1] == pytest.approx(expected, abs=1e-5)
        expected = -1.0 + 0.25 * expected


def test_dyna_learns_faster_than_q_learning_on_the_corridor() -> None:
    def total(cls: type) -> int:
        env = Corridor()
        agent = cls(
            env.observation_space, env.action_space, alpha=0.2, gamma=1.0, epsilon=0.0, seed=1
        )
        return sum(run_episode(agent, env, seed=1 if i == 0 else None) for i in range(8))

    assert total(SMDPDynaQ) < total(SMDPQLearning)


def test_dyna_file_round_trip(tmp_path: Path) -> None:
    env = Corridor()
    agent = SMDPDynaQ(
        env.observation_space, env.action_space, alpha=0.5, gamma=0.9, epsilon=0.1, seed=2
    )
    for i in range(5):
        run_episode(agent, env, seed=2 if i == 0 else None)
    path = agent.save(tmp_path / "hl.npz")
    loaded = load_agent(
        path, observation_space=env.observation_space, action_space=env.action_space
    )
    assert isinstance(loaded, SMDPDynaQ) and loaded.known_after == agent.known_after
    for s in range(5):
        np.testing.assert_allclose(loaded.q_values(s), agent.q_values(s), atol=1e-5)


def test_a_dyna_file_keeps_an_unconverged_plan(tmp_path: Path) -> None:
    """With one sweep per step the plans are far from converged; a loaded agent must act
    exactly as the one that was saved (its plan rebuilt from q_init did not)."""
    env = Corridor()
    agent = SMDPDynaQ(
        env.observation_space,
        env.action_space,
        alpha=0.5,
        gamma=0.9,
        epsilon=0.1,
        seed=2,
        sweeps=1,
    )
    for i in range(4):
        run_episode(agent, env, seed=2 if i == 0 else None)
    loaded = load_agent(
        agent.save(tmp_path / "hl.npz"),
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    for s in range(env.observation_space.n):
        np.testing.assert_array_equal(loaded.greedy_values(s), agent.greedy_values(s))
        np.testing.assert_array_equal(loaded.q_values(s), agent.q_values(s))


def test_bad_masks_and_settings() -> None:
    space = gym.spaces.Discrete(3)
    agent = SMDPQLearning(space, space, alpha=0.5, gamma=0.9, epsilon=0.1, seed=0)
    with pytest.raises(ValueError, match="action_mask"):
        agent.start(0, action_mask=np.zeros(3))
    with pytest.raises(ValueError, match="action_mask"):
        agent.act(0, action_mask=np.ones(2))
    with pytest.raises(ValueError, match="known_after"):
        SMDPDynaQ(space, space, alpha=0.5, gamma=0.9, epsilon=0.1, known_after=0)


def test_dyna_greedy_policy_never_picks_an_untried_option() -> None:
    space = gym.spaces.Discrete(3)
    agent = SMDPDynaQ(space, space, alpha=0.5, gamma=1.0, epsilon=0.0, seed=0, known_after=3)
    agent.start(0)
    agent.step(-5.0, 0, True, False)  # one (costly) try of some option in state 0
    tried = int(np.flatnonzero(agent._count[0].sum(axis=1))[0])
    assert agent.act(0, greedy=False) != tried  # optimism explores the untried ones
    assert agent.act(0, greedy=True) == tried  # the greedy policy uses data only


def test_dyna_bonus_keeps_retrying_an_unlucky_option_but_not_the_greedy_policy() -> None:
    """Two one-step options in one state: 0 costs 10, 1 costs 12 in its first two tries.

    Without a bonus, option 1 is dropped after its ``known_after`` tries; with bonus 8 its
    optimistic value -12 + 8 / sqrt(2) beats -10 + 8 / sqrt(n0) once option 0 has more tries,
    so behaviour tries it again, while the greedy plan still values both by their data alone.
    """
    space, two = gym.spaces.Discrete(1), gym.spaces.Discrete(2)

    def trained(bonus: float) -> SMDPDynaQ:
        agent = SMDPDynaQ(
            space, two, alpha=0.5, gamma=1.0, epsilon=0.0, seed=0, known_after=2, bonus=bonus
        )
        for option, cost in [(0, 10.0)] * 6 + [(1, 12.0)] * 2:
            agent.start(0)
            agent._a = option  # the try we want to record
            agent.step(-cost, 0, True, False)
        return agent

    plain, bonus = trained(0.0), trained(8.0)
    assert plain.q_values(0) == pytest.approx([-10.0, -12.0])
    assert bonus.q_values(0) == pytest.approx([-10.0 + 8 / np.sqrt(6), -12.0 + 8 / np.sqrt(2)])
    assert plain.act(0) == 0 and bonus.act(0) == 1  # epsilon 0: the behaviour plan decides
    assert bonus.greedy_values(0) == pytest.approx([-10.0, -12.0])
    assert bonus.act(0, greedy=True) == 0
    assert bonus.hyperparameters()["bonus"] == 8.0
    with pytest.raises(ValueError, match="bonus=-1"):
        SMDPDynaQ(space, two, alpha=0.5, gamma=1.0, epsilon=0.0, bonus=-1.0)


def test_dyna_bonus_is_capped_so_a_loop_of_cheap_options_stays_bounded() -> None:
    """States 0 and 1, option 0 swaps them for cost 1, option 1 ends the episode for cost 20.

    With bonus 25 an uncapped bonus makes the swap worth +24 per step, and at gamma = 1 the
    loop's value would grow with every sweep; capped at 0 it stays at 0 (= untried optimism).
    """
    states, two = gym.spaces.Discrete(2), gym.spaces.Discrete(2)
    agent = SMDPDynaQ(
        states, two, alpha=0.5, gamma=1.0, epsilon=0.0, seed=0, known_after=1, bonus=25.0
    )
    for s in (0, 1):
        agent.start(s)
        agent._a = 0
        agent.step(-1.0, 1 - s, False, False)  # swap
        agent._a = 1
        agent.step(-20.0, 0, True, False)  # end
    planned = np.stack([agent.q_values(s) for s in (0, 1)])
    np.testing.assert_allclose(planned, 0.0, atol=1e-6)  # -1 + 25 and -20 + 25: capped at free
    assert agent.greedy_values(0) == pytest.approx([-21.0, -20.0])  # greedy: data only


class MirrorLine(gym.Env):
    """States 0..4 in a row, ends 0 and 4 terminal; action 0 moves left, 1 right, 2 jumps to
    1 or 3 (from the centre only, by a coin). Mirror s -> 4 - s, left <-> right, jump fixed."""

    observation_space = gym.spaces.Discrete(5)
    action_space = gym.spaces.Discrete(3)


MIRROR = Symmetry(states=np.array([4, 3, 2, 1, 0]), actions=np.array([1, 0, 2]))


def mirror_agent(**kwargs) -> SMDPDynaQ:
    space = MirrorLine()
    kwargs = {"alpha": 0.5, "gamma": 1.0, "epsilon": 0.0, "seed": 0, "known_after": 1, **kwargs}
    return SMDPDynaQ(space.observation_space, space.action_space, **kwargs)


def try_option(agent: SMDPDynaQ, s: int, a: int, reward: float, s2: int, end: bool) -> None:
    """One episode of one option: ``a`` in ``s`` (whatever the agent chose) leads to ``s2``."""
    agent.start(s)
    agent._a = a
    agent.step(reward, s2, end, False)


def test_symmetric_dyna_knows_the_mirror_image_of_what_it_tried() -> None:
    """Only the left half is ever visited; the greedy policy of the right half comes from the
    mirrored samples (without the symmetry those options are untried and ruled out)."""
    for symmetries, expect in (((MIRROR,), 1), ((), None)):
        agent = mirror_agent(symmetries=symmetries)
        try_option(agent, 1, 0, -1.0, 0, True)  # left from 1 ends the episode
        try_option(agent, 2, 0, -1.0, 1, True)
        counts = agent._count.sum(axis=2)
        if expect is None:
            assert counts[3].sum() == 0 and agent.greedy_values(3).max() < -1e8
        else:
            assert counts[3, 1] == counts[1, 0] == 1  # right from 3 mirrors left from 1
            assert counts[2, 1] == counts[2, 0] == 1
            assert agent._count[3, 1, 5] == 1  # the terminal column maps to itself
            assert agent.act(3, greedy=True) == expect
            np.testing.assert_allclose(agent.greedy_values(3)[1], -1.0)


def test_a_pair_that_is_its_own_image_gets_one_sample_split_between_the_outcomes() -> None:
    agent = mirror_agent(symmetries=(MIRROR,), gamma=0.5, known_after=1)
    agent.start(2)
    agent._a = 2  # the jump from the centre: its own image
    agent.step(-3.0, 1, False, False, duration=2)
    np.testing.assert_allclose(agent._count[2, 2, :5], [0, 0.5, 0, 0.5, 0])
    assert agent._count[2, 2].sum() == 1  # one try towards known_after, not two
    np.testing.assert_allclose(agent._discount[2, 2].sum(), 0.25)  # gamma ** 2, weight 1
    np.testing.assert_allclose(agent._reward[2, 2], -3.0)  # still one sample's reward
    # the plan: -3 + 0.25 * (V(1) + V(3)) / 2 with the untried options of 1 and 3 at q_init 0
    np.testing.assert_allclose(agent.q_values(2)[2], -3.0)
    # ... and once left from 1 is known to end at once for -1, V(1) = V(3) = -1 by the mirror
    agent.start(1)
    agent._a = 0
    agent.step(-1.0, 0, True, False, duration=1)
    np.testing.assert_allclose(agent.greedy_values(2)[2], -3.0 + 0.25 * -1.0)


def test_masks_are_recorded_for_the_mirror_image_too() -> None:
    agent = mirror_agent(symmetries=(MIRROR,))
    agent.start(1, action_mask=np.array([1, 0, 1]))
    np.testing.assert_array_equal(agent._allowed[3], [False, True, True])


def test_symmetries_survive_a_file_round_trip(tmp_path: Path) -> None:
    agent = mirror_agent(symmetries=(MIRROR,))
    try_option(agent, 1, 0, -1.0, 0, True)
    loaded = load_agent(agent.save(tmp_path / "hl.npz"))
    assert isinstance(loaded, SMDPDynaQ) and len(loaded.symmetries) == 1
    np.testing.assert_array_equal(loaded.symmetries[0].states, MIRROR.states)
    np.testing.assert_array_equal(loaded.symmetries[0].actions, MIRROR.actions)
    try_option(loaded, 1, 0, -1.0, 0, True)  # a second try, mirrored by the loaded agent too
    assert loaded._count[3, 1, 5] == loaded._count[1, 0, 5] == 2


def test_bad_symmetries_are_refused() -> None:
    with pytest.raises(ValueError, match="permutation"):
        Symmetry(np.array([0, 0, 2, 3, 4]), MIRROR.actions)
    with pytest.raises(ValueError, match="agent has 5"):
        mirror_agent(symmetries=(Symmetry(np.arange(4), MIRROR.actions),))
    with pytest.raises(ValueError, match="not the identity"):
        mirror_agent(symmetries=(Symmetry(np.arange(5), np.arange(3)),))
    shift = Symmetry(np.array([1, 2, 3, 4, 0]), np.arange(3))
    with pytest.raises(ValueError, match="group"):
        mirror_agent(symmetries=(shift,))  # its powers are missing
    with pytest.raises(ValueError, match="a symmetry must be"):
        mirror_agent(symmetries=({"states": [0, 1]},))
