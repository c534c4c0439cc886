"""Same interface, proven: the skill env over CanBackend + SimulatedController(MujocoBackend)."""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import dexgrip  # noqa: F401 - registers the env ids
from dexgrip.agents import QLearning
from dexgrip.backends import MujocoBackend
from dexgrip.backends.can import CanBackend, SimulatedController, sim_settings
from dexgrip.backends.can.testing import ThreadGuard, unique_channel
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.training.loop import evaluate, train

pytestmark = pytest.mark.timeout(60)
SKILL = "rotate_right"


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


@pytest.fixture
def can_backend() -> Iterator[CanBackend]:
    physics = MujocoBackend()
    settings = sim_settings(physics)
    channel = unique_channel()
    with SimulatedController(physics, interface="virtual", channel=channel, own_backend=True):
        with CanBackend("virtual", channel, **settings) as be:
            yield be


def scripted(env: gym.Env, steps: int, seed: int) -> list[tuple[np.ndarray, float, float]]:
    policy = HandCodedSkill(SKILL)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        out.append((obs.copy(), float(reward), float(info["height"])))
        if terminated or truncated:
            break
    return out


def test_skill_env_over_can_sees_what_the_direct_env_sees(can_backend: CanBackend) -> None:
    direct = gym.make("dexgrip/Skill-v0", skill=SKILL)
    over_can = gym.make("dexgrip/Skill-v0", skill=SKILL, backend=can_backend)
    try:
        a = scripted(direct, 12, seed=3)
        b = scripted(over_can, 12, seed=3)
    finally:
        direct.close()
        over_can.close()
    assert len(a) == len(b) == 12
    for (obs_a, r_a, h_a), (obs_b, r_b, h_b) in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)  # same discrete states
        # 1e-4 rad targets and 3e-5 quaternion steps on the wire: close, not bit-equal
        assert r_b == pytest.approx(r_a, abs=1.5)  # degrees per step
        assert h_b == pytest.approx(h_a, abs=1e-3)


def test_agent_trained_on_one_backend_runs_on_the_other(can_backend: CanBackend) -> None:
    over_can = gym.make("dexgrip/Skill-v0", skill=SKILL, backend=can_backend)
    direct = gym.make("dexgrip/Skill-v0", skill=SKILL)
    try:
        agent = QLearning(
            over_can.observation_space,
            over_can.action_space,
            alpha=0.2,
            gamma=0.9,
            epsilon=0.3,
            seed=0,
        )
        trained = train(over_can, agent, 3, seed=0, max_steps=10)
        assert trained.lengths.sum() > 0 and np.isfinite(trained.returns).all()
        assert agent.memory_bytes() > 0
        on_direct = evaluate(direct, agent, 1, seed=1, max_steps=8)
        assert on_direct.lengths[0] > 0
        more = train(direct, agent, 2, seed=2, max_steps=8)  # and back again
        on_can = evaluate(over_can, agent, 1, seed=3, max_steps=8)
        assert more.lengths.sum() > 0 and on_can.lengths[0] > 0
    finally:
        over_can.close()
        direct.close()
    assert can_backend.stats["malformed"] == 0 and can_backend.stats["unknown"] == 0


def test_default_limits_are_the_models_actuator_ranges() -> None:
    from dexgrip.backends.can.backend import DEFAULT_ACTOR_HIGH, DEFAULT_ACTOR_LOW

    with MujocoBackend() as physics:
        np.testing.assert_allclose(DEFAULT_ACTOR_LOW, physics.actor_low, atol=1e-6)
        np.testing.assert_allclose(DEFAULT_ACTOR_HIGH, physics.actor_high, atol=1e-6)
