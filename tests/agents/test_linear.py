"""Linear SARSA(lambda) / Watkins Q(lambda): dense references, Mountain Car, files, bad input."""

from __future__ import annotations

import itertools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from dexgrip.agents.base import load_agent
from dexgrip.agents.features import RBFFeatures, TileCoder
from dexgrip.agents.linear import LinearQLambda, LinearSarsaLambda
from dexgrip.agents.persistence import AgentFileError, SpaceMismatchError
from dexgrip.training import train


class Corridor(gym.Env):
    """1-D continuous corridor on [0, 1]: left/right move 0.1 +- noise; leaving it terminates.

    Reward -1 per step, +1 extra for leaving on the right. Starts uniformly in [0.3, 0.7].
    """

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.action_space = spaces.Discrete(2)
        self._x = 0.5

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(0.3, 0.7))
        return np.array([self._x]), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._x += (0.1 if action == 1 else -0.1) + float(self.np_random.normal(0.0, 0.03))
        done = not 0.0 <= self._x <= 1.0
        reward = -1.0 + (1.0 if self._x > 1.0 else 0.0)
        return np.array([min(max(self._x, 0.0), 1.0)]), reward, done, False, {}


def _record(agent: Any, env: gym.Env, seed: int) -> list[tuple[np.ndarray, int, float, bool]]:
    """Run one learning episode; returns (obs, action taken, reward, terminated) per step."""
    obs, _ = env.reset(seed=seed)
    a = agent.start(obs)
    out = []
    while True:
        nxt, r, term, trunc, _ = env.step(a)
        out.append((obs, a, float(r), bool(term)))
        a2 = agent.step(r, nxt, term, trunc)
        if a2 is None:
            out.append((nxt, -1, 0.0, True))
            return out
        obs, a = nxt, a2


def _reference(
    kind: str, steps: list, feats: RBFFeatures, n_actions: int, alpha: float, gamma: float,
    lam: float,
) -> np.ndarray:  # fmt: skip
    """Dense textbook implementations replaying the recorded actions."""
    nf = feats.n_features
    w = np.zeros(n_actions * nf)

    def phi(obs: np.ndarray, a: int) -> np.ndarray:
        x = np.zeros(n_actions * nf)
        x[a * nf : (a + 1) * nf] = feats.dense(obs)
        return x

    z = np.zeros_like(w)
    q_old = 0.0
    for (s, a, r, _), (s2, a2, _, _) in itertools.pairwise(steps):
        x = phi(s, a)
        terminal = a2 < 0
        x2 = np.zeros_like(w) if terminal else phi(s2, a2)
        if kind == "dutch":  # S&B 2nd ed. p. 307
            q, q2 = w @ x, w @ x2
            delta = r + gamma * q2 - q
            z = gamma * lam * z + (1 - alpha * gamma * lam * (z @ x)) * x
            w = w + alpha * (delta + q - q_old) * z - alpha * (q - q_old) * x
            q_old = q2
        elif kind == "accumulating":
            delta = r + gamma * (w @ x2) - w @ x
            z = z + x
            w = w + alpha * delta * z
            z = gamma * lam * z
        else:  # watkins, accumulating
            delta = r - w @ x
            z = z + x
            if terminal:
                w = w + alpha * delta * z
                continue
            qs = np.array([w @ phi(s2, b) for b in range(n_actions)])
            w = w + alpha * (delta + gamma * qs.max()) * z
            z = gamma * lam * z if qs[a2] == qs.max() else np.zeros_like(z)
    return w.reshape(n_actions, nf)


@pytest.mark.parametrize(
    ("cls", "trace", "kind"),
    [
        (LinearSarsaLambda, "dutch", "dutch"),
        (LinearSarsaLambda, "accumulating", "accumulating"),
        (LinearQLambda, "accumulating", "watkins"),
    ],
)
def test_matches_dense_textbook_reference(cls: type, trace: str, kind: str) -> None:
    env = Corridor()
    feats = RBFFeatures([0.0], [1.0], centres=6, width=0.8, cutoff=1e-3, size=None)
    agent = cls(
        env.observation_space, env.action_space, features=feats, alpha=0.1, gamma=0.95,
        epsilon=0.3, lam=0.8, trace=trace, trace_tol=0.0, seed=4,
    )  # fmt: skip
    for ep in range(5):
        steps = _record(agent, env, seed=10 + ep)
        if ep == 0:
            first = list(steps)
    # Replay the first episode from zero weights and compare with a fresh agent.
    fresh = cls(
        env.observation_space, env.action_space, features=feats, alpha=0.1, gamma=0.95,
        epsilon=0.3, lam=0.8, trace=trace, trace_tol=0.0, seed=4,
    )  # fmt: skip
    steps = _record(fresh, env, seed=10)
    assert [s[1] for s in steps] == [s[1] for s in first]
    want = _reference(kind, steps, feats, 2, alpha=0.1, gamma=0.95, lam=0.8)
    np.testing.assert_allclose(fresh.weights, want, atol=1e-12)
    assert len(steps) > 3


def test_lambda_zero_traces_are_one_step_sarsa() -> None:
    env = Corridor()
    feats = TileCoder([0.0], [1.0], n_tilings=4, partitions=4)
    weights = []
    for trace in ("dutch", "accumulating", "replacing"):
        agent = LinearSarsaLambda(
            env.observation_space, env.action_space, features=feats, alpha=0.1, gamma=0.9,
            epsilon=0.2, lam=0.0, trace=trace, seed=1,
        )  # fmt: skip
        train(env, agent, 20, seed=3)
        weights.append(agent.weights.copy())
    np.testing.assert_allclose(weights[0], weights[1], atol=1e-12)
    np.testing.assert_allclose(weights[0], weights[2], atol=1e-12)


def test_watkins_cuts_traces_after_exploration() -> None:
    env = Corridor()
    agent = LinearQLambda(
        env.observation_space, env.action_space, features=TileCoder([0.0], [1.0], n_tilings=2),
        alpha=0.1, gamma=0.9, epsilon=1.0, lam=1.0, seed=0,
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    a = agent.start(obs)
    cut = kept = 0
    for _ in range(30):
        nxt, r, term, trunc, _ = env.step(a)
        q_before = agent.q_values(nxt)
        a = agent.step(r, nxt, term, trunc)
        if a is None:
            break
        if q_before[a] < q_before.max():
            assert agent._z.active.size == 0
            cut += 1
        else:
            assert agent._z.active.size > 0
            kept += 1
    assert cut > 0 and kept > 0


def _mountain_car(seed: int, lam: float, cls: type = LinearSarsaLambda) -> np.ndarray:
    env = gym.make("MountainCar-v0", max_episode_steps=10_000)  # lift the 200-step limit
    coder = TileCoder.from_space(env.observation_space, n_tilings=8, partitions=8)
    agent = cls(
        env.observation_space, env.action_space, features=coder, alpha=0.5 / 8, gamma=1.0,
        epsilon=0.0, lam=lam, q_init=0.0, seed=seed,
    )  # fmt: skip
    return train(env, agent, 100, seed=seed).lengths


def test_mountain_car_example_10_1() -> None:
    """S&B Example 10.1: one-step semi-gradient SARSA, 8 tilings of 8 x 8, alpha = 0.5 / 8."""
    lengths = _mountain_car(seed=0, lam=0.0)
    late = lengths[49:100].mean()
    assert late < 200.0
    assert late < lengths[:49].mean() < lengths[:10].mean()  # falling
    assert lengths[75:100].mean() < lengths[49:75].mean()  # still falling within 50-100


def test_mountain_car_rbf_true_online_sarsa() -> None:
    env = gym.make("MountainCar-v0", max_episode_steps=10_000)
    rbf = RBFFeatures.from_space(
        env.observation_space, centres=10, width=0.7, cutoff=0.01, max_active=16, size=None
    )
    agent = LinearSarsaLambda(
        env.observation_space, env.action_space, features=rbf, alpha=0.1, gamma=1.0,
        epsilon=0.0, lam=0.9, seed=0,
    )  # fmt: skip
    lengths = train(env, agent, 100, seed=0).lengths
    assert lengths[49:100].mean() < 200.0 < lengths[:10].mean()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("cls", "lam"), [(LinearSarsaLambda, 0.0), (LinearSarsaLambda, 0.9), (LinearQLambda, 0.9)]
)
def test_mountain_car_over_seeds(cls: type, lam: float) -> None:
    runs = np.array([_mountain_car(seed, lam, cls) for seed in range(3)])
    mean = runs.mean(axis=0)
    assert mean[49:100].mean() < 200.0
    assert mean[49:100].mean() < mean[25:49].mean() < mean[:25].mean()


def test_save_load_round_trip(tmp_path: Any) -> None:
    env = gym.make("MountainCar-v0", max_episode_steps=300)
    coder = TileCoder.from_space(env.observation_space, n_tilings=8, subsets="singles")
    for cls in (LinearSarsaLambda, LinearQLambda):
        agent = cls(
            env.observation_space, env.action_space, features=coder, alpha=0.05, gamma=1.0,
            epsilon=0.1, lam=0.5, seed=2,
        )  # fmt: skip
        train(env, agent, 3, seed=0)
        path = agent.save(tmp_path / f"{cls.algorithm}.npz")
        back = cls.load(path)
        again = load_agent(path)
        rng = np.random.default_rng(0)
        obs = rng.uniform(env.observation_space.low, env.observation_space.high, size=(200, 2))
        for o in obs:
            g = agent.greedy_action(o)
            assert back.greedy_action(o) == g == again.greedy_action(o)
        np.testing.assert_array_equal(back.weights, agent.weights)
        assert back.hyperparameters() == agent.hyperparameters()
        with pytest.raises(SpaceMismatchError):
            cls.load(path, action_space=spaces.Discrete(4))
    with np.load(path, allow_pickle=False) as data:  # weights of the wrong shape
        arrays = {k: data[k] for k in data.files}
    arrays["weights"] = arrays["weights"][:, :5].copy()
    np.savez(path, **arrays)
    with pytest.raises(AgentFileError, match=r"weights must be float \(3, "):
        load_agent(path)


def test_memory_and_defaults() -> None:
    box = spaces.Box(0.0, 1.0, shape=(12,), dtype=np.float64)
    agent = LinearSarsaLambda(box, spaces.Discrete(49), alpha=0.01, gamma=0.9, epsilon=0.1)
    assert agent.features.n_tilings == 16 and agent.features.n_active == 16
    assert agent.weights.shape == (49, 1 << 16)
    assert agent.memory_bytes() >= 49 * (1 << 16) * 8
    q = agent.q_values(np.full(12, 0.5))
    np.testing.assert_allclose(q, 0.0)
    opt = LinearSarsaLambda(box, spaces.Discrete(3), alpha=0.01, gamma=0.9, epsilon=0.0, q_init=2)
    np.testing.assert_allclose(opt.q_values(np.full(12, 0.2)), 2.0)  # tile coding: exact q_init


def test_bad_input() -> None:
    box = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float64)
    act = spaces.Discrete(3)
    kw = {"alpha": 0.1, "gamma": 0.9, "epsilon": 0.1}
    with pytest.raises(TypeError, match="Box"):
        LinearSarsaLambda(spaces.Discrete(5), act, **kw)
    with pytest.raises(TypeError, match="Discrete"):
        LinearSarsaLambda(box, spaces.Box(-1.0, 1.0, shape=(1,)), **kw)
    with pytest.raises(ValueError, match="dimensions"):
        LinearSarsaLambda(box, act, features=TileCoder([0.0], [1.0]), **kw)
    with pytest.raises(ValueError, match="trace"):
        LinearSarsaLambda(box, act, trace="dutch-ish", **kw)
    with pytest.raises(ValueError, match="trace"):
        LinearQLambda(box, act, trace="dutch", **kw)
    with pytest.raises(ValueError, match="lam"):
        LinearQLambda(box, act, lam=1.5, **kw)
    with pytest.raises(ValueError, match="alpha"):
        LinearQLambda(box, act, alpha=-0.1, gamma=0.9, epsilon=0.1)
    agent = LinearSarsaLambda(box, act, **kw)
    with pytest.raises(ValueError, match="2"):
        agent.act(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        agent.start(np.array([np.nan, 0.0]))
