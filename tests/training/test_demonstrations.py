"""Demonstrations from a Minari dataset: the training env's shaping and view, and a seeded table
that acts like the recorded gait."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dexgrip  # noqa: F401  (registers the envs)

pytest.importorskip("minari")
pytest.importorskip("h5py")

from dexgrip.envs.observations import agent_observation
from dexgrip.training.datasets import DatasetError, open_dataset
from dexgrip.training.demonstrations import _shaped, _step_infos, dataset_rollouts
from dexgrip.training.recording import GaitPolicy, RandomActions, record
from dexgrip.training.skill_config import default_config
from dexgrip.training.skill_eval import evaluate_skill
from dexgrip.training.skill_trainer import make_agent, train_skill
from dexgrip.training.skill_training_env import make_skill_env

SKILL = "rotate_right"


@pytest.fixture(autouse=True)
def _root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))


def _record(dataset_id: str, policy: object, steps: int, seed: int, skill: str = SKILL) -> None:
    env = gym.make("dexgrip/Skill-v0", skill=skill)
    try:
        record(dataset_id, env, policy, steps, seed=seed)  # type: ignore[arg-type]
    finally:
        env.close()


@pytest.mark.parametrize(("policy", "observation"), [("gait", "both"), ("random", "sensed")])
def test_dataset_steps_get_the_training_envs_shaping_and_view(
    policy: str, observation: str
) -> None:
    """The recorded episode, stepped again through the training env (``SkillStarts`` without
    start variation: its reset seed is the recorder's first episode seed), earns the rewards
    and shows the observations the dataset's are turned into."""
    pol = GaitPolicy(SKILL) if policy == "gait" else RandomActions(49, seed=1)
    _record(f"dexgrip/{SKILL}/{policy}-v0", pol, 40, seed=11)

    ds = open_dataset(f"dexgrip/{SKILL}/{policy}-v0")
    ep = ds[0]
    env = make_skill_env(
        SKILL, drop_penalty=-100.0, progress_clip=5.0, grasp_bonus=3.0, max_steps=100,
        observation=observation,
    )  # fmt: skip
    try:
        obs, _ = env.reset(seed=11)
        rewards, views = [], [obs]
        for a in ep.actions:
            obs, r, _, _, _ = env.step(int(a))
            rewards.append(r)
            views.append(obs)
        shaped = _shaped(env, ep)
        np.testing.assert_allclose(shaped, rewards, rtol=0, atol=1e-9)
        step_infos = _step_infos(ep.infos, observation, "the dataset")
        for t, view in enumerate(views):
            mine = agent_observation(ep.observations[t], step_infos[t], observation)
            np.testing.assert_array_equal(mine, view)
        if observation == "sensed":  # the ball moved: its bins are not all the first
            assert np.asarray(views)[:, 24:].any()
        extra = shaped - ep.rewards
        raw = ep.infos["reward_terms"]["progress"][1:]
        clipped = np.clip(raw, -5.0, 5.0) - raw
        if policy == "gait":  # the gait passes the grasp levels and turns > 5 deg per step
            assert np.isclose(extra - clipped, 3.0, atol=1e-9).any() and (clipped != 0).any()
        else:  # random actions drop the ball
            assert ep.terminations[-1] and extra[-1] <= -100.0
        agent = make_agent(env, default_config(SKILL, observation=observation))
        (rollout,) = dataset_rollouts(ds, env, agent, SKILL, 1)
        assert [t[1] for t in rollout] == list(ep.actions)
        assert [t[0] for t in rollout] == [agent.indexer(v) for v in views[:-1]]
        np.testing.assert_allclose([t[2] for t in rollout], shaped)
    finally:
        env.close()


def test_a_table_seeded_from_a_gait_dataset_acts_like_the_gait() -> None:
    _record(f"dexgrip/{SKILL}/gait-v0", GaitPolicy(SKILL), 400, seed=4)
    cfg = default_config(
        SKILL, demo_dataset=f"dexgrip/{SKILL}/gait-v0", demo_episodes=4, episodes=0
    )
    res = train_skill(SKILL, cfg)
    assert res.demo["episodes"] == 4 and res.demo["transitions"] == 400
    grasp = {"warmup_steps": 0, "chain_prob": 0.0, "max_steps": 40, "observation": "both"}
    m = evaluate_skill(SKILL, res.agent, 4, seed=9, **grasp)
    assert m.drop_rate == 0.0 and m.progress_per_action > 3.0  # the gait's pace (6 deg/action)
    assert m.success_rate == 1.0


def test_a_dataset_of_another_skill_is_refused() -> None:
    _record("dexgrip/lift/gait-v0", GaitPolicy("lift"), 5, seed=0, skill="lift")
    cfg = default_config(SKILL, demo_dataset="dexgrip/lift/gait-v0", episodes=0)
    with pytest.raises(DatasetError, match="lift.*record --skill rotate_right"):
        train_skill(SKILL, cfg)
    with pytest.raises(DatasetError, match="no Minari dataset"):
        train_skill(SKILL, default_config(SKILL, demo_dataset="dexgrip/none/x-v0", episodes=0))


def test_a_replayed_transition_counts_one_visit_however_many_sweeps() -> None:
    from gymnasium import spaces

    from dexgrip.agents import QLambda
    from dexgrip.training.demonstrations import replay_backwards

    agent = QLambda(spaces.Discrete(4), spaces.Discrete(3), alpha=0.1, gamma=0.9, epsilon=0.1)
    rollouts = [[(0, 1, 0.0, 1, False), (1, 2, 1.0, 2, True)], [(0, 1, 0.0, 3, True)]]
    replay_backwards(agent, rollouts, sweeps=3, alpha=0.5)
    assert agent.visits(0).tolist() == [0, 2, 0]
    assert agent.visits(1).tolist() == [0, 0, 1]
    assert agent.q_values(1)[2] > 0  # and the sweeps did learn


def test_a_dataset_without_the_sensors_cannot_seed_a_sensed_agent() -> None:
    levels = np.zeros((3, 12), dtype=np.int64)
    old = {"levels": levels, "gyro": np.zeros((3, 3))}  # layout 1: no lift
    with pytest.raises(DatasetError, match="no IR lift and IMU rate .*record it again"):
        _step_infos(old, "sensed", "dexgrip/x/old-v0")
    assert [i.keys() for i in _step_infos(old, "both", "dexgrip/x/old-v0")] == [{"levels"}] * 3
