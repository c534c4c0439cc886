"""Tabular TD agents: pure maths, textbook results (Sutton & Barto 2nd ed.), equivalences."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from dexgrip.agents import Linear, QLambda, QLearning, Sarsa, SarsaLambda
from dexgrip.agents.tabular import (
    SparseTraces,
    epsilon_greedy,
    greedy_action,
    mark_trace,
    td_error,
)
from dexgrip.training import evaluate, train

ALL = (QLearning, Sarsa, QLambda, SarsaLambda)
LAMBDA = (QLambda, SarsaLambda)


class RandomWalk(gym.Env):
    """S&B Example 6.2: states 1..n (0 and n+1 terminal), start in the middle, one action.

    Reward +1 on reaching the right end, else 0. True values: i / (n + 1).
    """

    def __init__(self, n: int = 5) -> None:
        self.n = n
        self.observation_space = spaces.Discrete(n + 2)
        self.action_space = spaces.Discrete(1)
        self._s = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        self._s = (self.n + 1) // 2
        return self._s, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        self._s += 1 if self.np_random.random() < 0.5 else -1
        right = self._s == self.n + 1
        return self._s, float(right), right or self._s == 0, False, {}


class Chain(gym.Env):
    """Deterministic chain 0 -> 1 -> ... -> n-1 -> terminal, reward 1 on the last step."""

    def __init__(self, n: int = 3, n_actions: int = 1) -> None:
        self.n = n
        self.observation_space = spaces.Discrete(n + 1)
        self.action_space = spaces.Discrete(n_actions)
        self._s = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        self._s = 0
        return 0, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        self._s += 1
        end = self._s == self.n
        return self._s, float(end), end, False, {}


def make(cls: type, env: gym.Env, **kw: Any) -> Any:
    if cls not in LAMBDA:
        kw.pop("lam", None)
        kw.pop("trace", None)
    return cls(env.observation_space, env.action_space, **kw)


# --- pure functions ---------------------------------------------------------------------------
def test_td_error_hand_values() -> None:
    assert td_error(1.0, 0.9, 2.0, 0.5, False) == pytest.approx(1.0 + 1.8 - 0.5)
    assert td_error(1.0, 0.9, 2.0, 0.5, True) == pytest.approx(0.5)


def test_mark_trace_kinds() -> None:
    assert mark_trace(0.5, "accumulating", 0.1) == 1.5
    assert mark_trace(0.5, "replacing", 0.1) == 1.0
    assert mark_trace(0.5, "dutch", 0.1) == pytest.approx(0.9 * 0.5 + 1.0)
    with pytest.raises(ValueError, match="accumulating"):
        mark_trace(0.5, "bogus", 0.1)


def test_greedy_breaks_ties_uniformly() -> None:
    rng = np.random.default_rng(0)
    q = np.array([1.0, 3.0, 3.0, 0.0], dtype=np.float32)
    picks = np.bincount([greedy_action(q, rng) for _ in range(2000)], minlength=4)
    assert picks[0] == picks[3] == 0
    assert 900 < picks[1] < 1100
    assert greedy_action(np.array([0.0, 5.0]), rng) == 1


def test_epsilon_greedy_rates() -> None:
    rng = np.random.default_rng(1)
    q = np.array([0.0, 1.0, 0.0, 0.0])
    assert all(epsilon_greedy(q, 0.0, rng) == 1 for _ in range(100))
    acts = np.array([epsilon_greedy(q, 0.4, rng) for _ in range(20000)])
    # P(greedy) = 1 - eps + eps / n = 0.7
    assert abs((acts == 1).mean() - 0.7) < 0.015


def test_sparse_traces_decay_and_cutoff() -> None:
    tr = SparseTraces("accumulating", n_actions=3, cutoff=1e-2)
    tr.mark(0, 1, 0.1)
    tr.decay(0.5)
    tr.mark(0, 1, 0.1)  # 0.5 + 1
    tr.mark(4, 2, 0.1)
    assert len(tr) == 2
    np.testing.assert_allclose(tr.e[: tr.n], [1.5, 1.0])
    for _ in range(7):  # 1.0 * 0.5**7 = 0.0078 < 1e-2 <= 1.5 * 0.5**7 = 0.0117
        tr.decay(0.5)
    assert len(tr) == 1 and tr.rows[0] == 0 and tr.actions[0] == 1
    tr.decay(0.0)
    assert len(tr) == 0
    for i in range(200):  # growth beyond the initial capacity
        tr.mark(i, 0, 0.1)
    assert len(tr) == 200 and sorted(tr.rows[:200].tolist()) == list(range(200))


# --- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", ALL)
@pytest.mark.parametrize(
    ("obs", "act"),
    [
        (spaces.Discrete(4), spaces.Box(-1, 1, (2,))),
        (spaces.Dict({"a": spaces.Discrete(2)}), spaces.Discrete(2)),
        (spaces.Box(-1, 1, (2,)), spaces.Discrete(2)),
        (spaces.Discrete(4), spaces.MultiDiscrete([2, 2])),
    ],
)
def test_unsupported_spaces_raise_type_error(cls: type, obs: Any, act: Any) -> None:
    with pytest.raises(TypeError, match="Discrete"):
        cls(obs, act, alpha=0.1, gamma=0.9, epsilon=0.1)


@pytest.mark.parametrize("cls", ALL)
@pytest.mark.parametrize(
    "bad",
    [
        {"alpha": -0.1},
        {"alpha": 1.5},
        {"gamma": 1.01},
        {"gamma": -1.0},
        {"epsilon": 2.0},
        {"epsilon": float("nan")},
        {"alpha": Linear(1.0, 2.0, 10)},
        {"epsilon": Linear(-0.5, 0.1, 10)},
    ],
)
def test_out_of_range_hyperparameters(cls: type, bad: dict) -> None:
    kw = {"alpha": 0.1, "gamma": 0.9, "epsilon": 0.1, **bad}
    with pytest.raises(ValueError, match=next(iter(bad))):
        cls(spaces.Discrete(3), spaces.Discrete(2), **kw)


@pytest.mark.parametrize("cls", LAMBDA)
@pytest.mark.parametrize("bad", [{"lam": -0.1}, {"lam": 1.2}, {"trace": "bogus"}])
def test_lambda_agent_bad_input(cls: type, bad: dict) -> None:
    kw = {"alpha": 0.1, "gamma": 0.9, "epsilon": 0.1, **bad}
    with pytest.raises(ValueError, match=r"lam|trace"):
        cls(spaces.Discrete(3), spaces.Discrete(2), **kw)


def test_step_outside_episode_raises() -> None:
    agent = Sarsa(spaces.Discrete(3), spaces.Discrete(2), alpha=0.1, gamma=0.9, epsilon=0.1)
    with pytest.raises(RuntimeError, match="start"):
        agent.step(0.0, 1, False, False)


def test_observation_outside_space_raises() -> None:
    agent = Sarsa(spaces.Discrete(3), spaces.Discrete(2), alpha=0.1, gamma=0.9, epsilon=0.1)
    with pytest.raises(ValueError, match="outside"):
        agent.act(3)


# --- textbook results -------------------------------------------------------------------------
def test_example_6_2_first_episode_changes_only_the_last_state() -> None:
    """S&B Fig. 6.2 (left): TD(0), V = 0.5 initially, alpha 0.1: after episode 1 only the
    state next to the exit moves, to 0.45 (left exit) or 0.55 (right exit)."""
    env = RandomWalk()
    agent = Sarsa(
        env.observation_space,
        env.action_space,
        alpha=0.1,
        gamma=1.0,
        epsilon=0.0,
        q_init=0.5,
        seed=0,
    )
    res = train(env, agent, 1, seed=3)
    values = np.array([agent.q_values(s)[0] for s in range(1, 6)])
    changed = np.flatnonzero(values != 0.5)
    assert changed.size == 1
    if res.returns[0] == 1.0:
        assert changed[0] == 4 and values[4] == pytest.approx(0.55)
    else:
        assert changed[0] == 0 and values[0] == pytest.approx(0.45)


@pytest.mark.parametrize(
    ("cls", "lam", "trace"),
    [
        (QLearning, 0.0, ""),
        (Sarsa, 0.0, ""),
        (SarsaLambda, 0.5, "accumulating"),
        (SarsaLambda, 0.9, "replacing"),
        (SarsaLambda, 0.8, "dutch"),
        (QLambda, 0.7, "accumulating"),
    ],
)
def test_random_walk_values(cls: type, lam: float, trace: str) -> None:
    """5-state random walk (S&B Example 6.2): values converge to 1/6 .. 5/6."""
    env = RandomWalk()
    agent = make(
        cls,
        env,
        alpha=Linear(0.1, 0.005, 1500),
        gamma=1.0,
        epsilon=0.0,
        lam=lam,
        trace=trace,
        q_init=0.5,
        seed=1,
    )
    train(env, agent, 2000, seed=2)
    values = np.array([agent.q_values(s)[0] for s in range(1, 6)])
    np.testing.assert_allclose(values, np.arange(1, 6) / 6, atol=0.05)


@pytest.mark.parametrize("trace", ["accumulating", "replacing", "dutch"])
@pytest.mark.parametrize("cls", LAMBDA)
def test_traces_hand_computed_chain(cls: type, trace: str) -> None:
    """Chain 0 -> 1 -> 2 -> end, reward 1 at the end, Q = 0: only the last delta is 1, so
    Q(s) = alpha * e(s) with e = (gamma lam)^k: 0.125, 0.25, 0.5 for alpha 0.5, gamma lam 0.5."""
    env = Chain(3)
    agent = make(cls, env, alpha=0.5, gamma=1.0, epsilon=0.0, lam=0.5, trace=trace, seed=0)
    train(env, agent, 1, seed=0)
    got = [agent.q_values(s)[0] for s in range(3)]
    assert got == pytest.approx([0.125, 0.25, 0.5])
    assert len(agent.traces) == 0


def test_watkins_cuts_traces_after_exploratory_action() -> None:
    """Q(lambda) keeps no trace after a non-greedy next action; SARSA(lambda) keeps them all."""
    env = Chain(30, n_actions=2)
    kw = {"alpha": 1e-6, "gamma": 1.0, "epsilon": 1.0, "lam": 1.0, "seed": 4}
    for cls in LAMBDA:
        agent = make(cls, env, **kw)
        for s in range(30):  # action 0 greedy everywhere
            agent.table.values(agent.table.row(s))[:] = [1.0, 0.0]
        obs, _ = env.reset(seed=0)
        a = agent.start(obs)
        since_cut, cuts = 1, 0
        while a is not None:
            obs, r, term, trunc, _ = env.step(a)
            a = agent.step(r, obs, term, trunc)
            if a is None:
                break
            if cls is QLambda and a == 1:  # exploratory: Watkins keeps nothing
                assert len(agent.traces) == 0
                since_cut, cuts = 1, cuts + 1
                continue
            assert len(agent.traces) == since_cut
            since_cut += 1
        assert len(agent.traces) == 0  # cleared at the end
        assert (cuts > 5) if cls is QLambda else (cuts == 0)


def _rollout(env: gym.Env, agent: Any, episodes: int, seed: int) -> list[int]:
    actions: list[int] = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        a = agent.start(obs)
        while a is not None:
            actions.append(a)
            obs, r, term, trunc, _ = env.step(a)
            a = agent.step(r, obs, term, trunc)
    return actions


@pytest.mark.parametrize("trace", ["accumulating", "replacing", "dutch"])
@pytest.mark.parametrize(("lam_cls", "one_cls"), [(QLambda, QLearning), (SarsaLambda, Sarsa)])
@pytest.mark.parametrize("env_id", ["CliffWalking-v1", "FrozenLake-v1"])
def test_lambda_zero_equals_one_step(lam_cls: type, one_cls: type, trace: str, env_id: str):
    env = gym.make(env_id, max_episode_steps=100)
    kw = {"alpha": 0.3, "gamma": 0.95, "epsilon": 0.2, "seed": 11}
    lam_agent = lam_cls(env.observation_space, env.action_space, lam=0.0, trace=trace, **kw)
    one_agent = one_cls(env.observation_space, env.action_space, **kw)
    a1 = _rollout(env, lam_agent, 60, seed=5)
    a2 = _rollout(env, one_agent, 60, seed=5)
    assert a1 == a2
    np.testing.assert_array_equal(lam_agent.table.to_array(), one_agent.table.to_array())
    assert lam_agent.table.n_rows > 5


@pytest.mark.parametrize("cls", ALL)
def test_sparse_and_dense_tables_agree(cls: type) -> None:
    env = gym.make("FrozenLake-v1")
    kw = {"alpha": 0.2, "gamma": 0.95, "epsilon": 0.3, "lam": 0.8, "seed": 2}
    sparse, dense = make(cls, env, table="sparse", **kw), make(cls, env, table="dense", **kw)
    assert sparse.table.kind == "sparse" and dense.table.kind == "dense"
    assert _rollout(env, sparse, 80, 1) == _rollout(env, dense, 80, 1)
    for s in range(16):
        np.testing.assert_array_equal(sparse.q_values(s), dense.q_values(s))


def test_cliff_walking_example_6_6() -> None:
    """S&B Example 6.6: epsilon 0.1, alpha 0.5. SARSA's online return beats Q-learning's;
    Q-learning's greedy path is the optimal one along the cliff (13 steps), SARSA's the safer
    longer one."""
    env = gym.make("CliffWalking-v1")
    online, path = {}, {}
    for cls in (Sarsa, QLearning):
        rets, lens = [], []
        for seed in range(3):
            agent = cls(
                env.observation_space,
                env.action_space,
                alpha=0.5,
                gamma=1.0,
                epsilon=0.1,
                seed=seed,
            )
            rets.append(train(env, agent, 500, seed=seed).returns[100:].mean())
            greedy = evaluate(env, agent, 1, seed=0, max_steps=100)
            assert greedy.returns[0] == -greedy.lengths[0]  # never falls off
            lens.append(int(greedy.lengths[0]))
        online[cls], path[cls] = float(np.mean(rets)), lens
    assert online[Sarsa] > online[QLearning] + 10  # about -25 vs -50 in the book's Fig.
    assert online[Sarsa] > -35
    assert path[QLearning] == [13, 13, 13]
    assert all(n >= 15 for n in path[Sarsa])


@pytest.mark.parametrize("cls", ALL)
def test_learns_deterministic_frozen_lake(cls: type) -> None:
    env = gym.make("FrozenLake-v1", is_slippery=False)
    agent = make(cls, env, alpha=0.5, gamma=0.95, epsilon=0.2, lam=0.8, seed=0)
    train(env, agent, 300, seed=0)
    assert evaluate(env, agent, 5, seed=1).returns.tolist() == [1.0] * 5


@pytest.mark.parametrize("cls", [QLearning, SarsaLambda])
def test_learns_taxi(cls: type) -> None:
    env_id = "Taxi-v4" if "Taxi-v4" in gym.registry else "Taxi-v3"
    env = gym.make(env_id)
    agent = make(cls, env, alpha=0.5, gamma=0.99, epsilon=Linear(0.3, 0.0, 1000), lam=0.5, seed=1)
    res = train(env, agent, 1500, seed=1)
    assert res.returns[-100:].mean() > 5.0  # random policy: about -770
    ev = evaluate(env, agent, 50, seed=7)
    assert np.median(ev.returns) >= 5.0
    assert (ev.returns > 0).mean() >= 0.85


@pytest.mark.parametrize("cls", LAMBDA)
def test_traces_cleared_on_truncation(cls: type) -> None:
    env = gym.make("FrozenLake-v1", is_slippery=False, max_episode_steps=3)
    agent = make(cls, env, alpha=0.1, gamma=0.9, epsilon=0.0, lam=0.9, q_init=1.0, seed=0)
    agent.table.values(agent.table.row(0))[:] = [2.0, 0.0, 0.0, 0.0]
    # greedy "left" in the corner: stays in state 0, never terminates
    obs, _ = env.reset(seed=0)
    a = agent.start(obs)
    steps = 0
    while a is not None:
        obs, r, term, trunc, _ = env.step(a)
        steps += 1
        a = agent.step(r, obs, term, trunc)
        if a is not None:
            assert len(agent.traces) >= 1
    assert trunc and not term and steps == 3
    assert len(agent.traces) == 0
    assert agent.episodes == 1


def test_schedules_follow_episodes() -> None:
    env = Chain(2)
    agent = Sarsa(
        env.observation_space,
        env.action_space,
        alpha=Linear(0.5, 0.1, 4),
        gamma=1.0,
        epsilon=Linear(1.0, 0.0, 2),
        seed=0,
    )
    seen = []
    for _ in range(6):
        train(env, agent, 1, seed=None)
        seen.append((agent.alpha, agent.epsilon))
    assert seen[0] == (0.5, 1.0)
    assert seen[1] == pytest.approx((0.4, 0.5))
    assert seen[5] == pytest.approx((0.1, 0.0))
    assert agent.episodes == 6


def test_act_does_not_learn() -> None:
    env = gym.make("FrozenLake-v1")
    agent = QLambda(
        env.observation_space, env.action_space, alpha=0.5, gamma=0.9, epsilon=0.5, seed=0
    )
    train(env, agent, 20, seed=0)
    before = agent.table.to_array()
    for s in range(16):
        agent.act(s)
        agent.act(s, greedy=True)
    np.testing.assert_array_equal(agent.table.to_array(), before)


@pytest.mark.parametrize(
    ("kind", "expected"), [("accumulating", 1.5), ("replacing", 1.0), ("dutch", 0.9 * 0.5 + 1.0)]
)
def test_trace_revisit_hand_values(kind: str, expected: float) -> None:
    tr = SparseTraces(kind, n_actions=2)
    tr.mark(3, 1, 0.1)
    tr.decay(0.5)
    tr.mark(3, 1, 0.1)
    assert len(tr) == 1 and tr.e[0] == pytest.approx(expected)


def test_trace_length_bounded_by_cutoff() -> None:
    """gamma lam = 0.891, cut-off 1e-4: never more than ln(1e-4) / ln(0.891) + 1 = 80 entries."""
    space = spaces.MultiDiscrete([5] * 12)
    agent = SarsaLambda(
        space, spaces.Discrete(49), alpha=0.1, gamma=0.99, epsilon=0.5, lam=0.9, seed=0
    )
    space.seed(1)
    agent.start(space.sample())
    longest = 0
    for _ in range(1000):
        agent.step(-1.0, space.sample(), False, False)
        longest = max(longest, len(agent.traces))
    bound = int(np.log(1e-4) / np.log(0.99 * 0.9)) + 1
    assert 70 <= longest <= bound
    assert agent.table.n_rows == 1000


@pytest.mark.parametrize("cls", ALL)
def test_agents_follow_the_protocol(cls: type) -> None:
    from dexgrip.agents import AGENTS, Agent

    agent = make(cls, Chain(2), alpha=0.1, gamma=0.9, epsilon=0.1)
    assert isinstance(agent, Agent)
    assert AGENTS[cls.algorithm] is cls


@pytest.mark.parametrize("cls", [QLearning, Sarsa, QLambda, SarsaLambda])
@pytest.mark.parametrize("reward", [float("nan"), float("inf")])
def test_non_finite_reward_is_refused_before_learning(cls: Any, reward: float) -> None:
    agent = cls(spaces.Discrete(3), spaces.Discrete(2), alpha=0.5, gamma=0.9, epsilon=0.0, seed=0)
    agent.start(0)
    before = agent.table.values(agent.table.find(0)).copy()
    with pytest.raises(ValueError, match="not finite"):
        agent.step(reward, 1, False, False)
    assert agent.total_steps == 0
    np.testing.assert_array_equal(agent.table.values(agent.table.find(0)), before)
