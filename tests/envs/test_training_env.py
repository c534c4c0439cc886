"""``dexgrip/SkillTraining-v0``: the trainer's env, built from composable wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.envs.observations import AgentView, agent_observation, agent_observation_space
from dexgrip.envs.shaping import SkillShaping
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.envs.starts import SkillStarts
from dexgrip.training.skill_config import default_config
from dexgrip.training.skill_eval import RandomPolicy
from dexgrip.training.skill_training_env import make_skill_env


def _rollout(env: gym.Env, seed: int, steps: int) -> tuple[list, list]:
    obs, _ = env.reset(seed=seed)
    policy = RandomPolicy(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(policy.act())
        observations.append(obs)
        rewards.append(float(r))
        if term or trunc:
            obs, _ = env.reset()
            observations.append(obs)
    return observations, rewards


@pytest.mark.parametrize("skill", ["rotate_right", "lift"])
def test_gym_make_gives_the_trainers_env(skill: str) -> None:
    cfg = default_config(skill)
    trainer = make_skill_env(skill, **cfg.env_kwargs())
    kw = cfg.env_kwargs()
    made = gym.make(
        "dexgrip/SkillTraining-v0", skill=skill, max_episode_steps=kw.pop("max_steps"), **kw
    )
    try:
        assert made.observation_space == trainer.observation_space
        ours, theirs = _rollout(trainer, 3, 60), _rollout(made, 3, 60)
    finally:
        trainer.close()
        made.close()
    assert theirs[1] == ours[1]
    for a, b in zip(ours[0], theirs[0], strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_wrappers_compose_on_a_bare_skill_env() -> None:
    env = AgentView(SkillShaping(SkillStarts(SkillEnv("rotate_left")), drop_penalty=-5.0), "both")
    obs, info = env.reset(seed=0)
    assert info["start"] == "fresh" and env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs[12:], info["levels"])
    env.close()
    with pytest.raises(TypeError, match="SkillEnv"):
        SkillShaping(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="task_start"):
        SkillStarts(SkillEnv("rotate_left"), task_prob=0.5)


def test_one_definition_of_the_both_view() -> None:
    obs = np.arange(12) % 5
    levels = (np.arange(12) + 1) % 5
    both = agent_observation(obs, {"levels": levels}, "both")
    assert both.dtype == np.int64 and both.shape == (24,)
    np.testing.assert_array_equal(both, np.concatenate([obs, levels]))
    assert agent_observation(obs, None, "measured") is obs
    with pytest.raises(ValueError, match="needs the step's info"):
        agent_observation(obs, None, "both")


@pytest.mark.parametrize(
    ("lift", "gyro", "bins"),
    [
        (-0.001, (0.0, 0.0, 0.0), (0, 0)),  # below the lifting threshold, still
        (0.0, (0.2, 0.0, 0.0), (1, 1)),  # on the edges: the upper bin
        (0.012, (0.0, 0.6, 0.8), (2, 2)),  # 1 rad/s
        (0.05, (3.0, 0.0, 0.0), (3, 3)),
        (float("nan"), (float("nan"), 0.0, 0.0), (0, 0)),  # a glitch: the first bin
    ],
)
def test_the_sensed_view_bins_lift_and_rate(
    lift: float, gyro: tuple[float, float, float], bins: tuple[int, int]
) -> None:
    obs, levels = np.arange(12) % 5, (np.arange(12) + 2) % 5
    info = {"levels": levels, "lift": lift, "gyro": np.array(gyro)}
    view = agent_observation(obs, info, "sensed")
    assert view.dtype == np.int64 and view.shape == (26,)
    np.testing.assert_array_equal(view[:24], agent_observation(obs, info, "both"))
    assert tuple(view[24:]) == bins
    space = agent_observation_space(SkillEnv("rotate_left").observation_space, "sensed")
    assert space.contains(view) and tuple(space.nvec[24:]) == (4, 4)


def test_the_env_reports_the_lift_the_sensed_view_bins() -> None:
    env = SkillEnv("lift")
    _, info = env.reset(seed=0)
    assert info["lift"] < 0  # on the seat, below the lifting threshold
    assert info["lift"] == pytest.approx(info["height"] - env.lift_height)  # upright: +1
    env.close()


@pytest.mark.parametrize(("old", "new"), [("gamma", "lift_height"), ("epsilon", "step_reward")])
def test_the_old_threshold_names_say_the_new_ones(old: str, new: str) -> None:
    with pytest.raises(TypeError, match=f"use {new}="):
        SkillEnv("lift", **{old: 0.1})
    with pytest.raises(TypeError, match=f"use {new}="):
        gym.make("dexgrip/Skill-v0", skill="lift", **{old: 0.1})


def test_ball_in_hand_is_public() -> None:
    env = SkillEnv("rotate_left")
    _, info = env.reset(seed=0)
    assert env.ball_held and env.ball_in_hand(info["height"])
    assert not env.ball_in_hand(env.lift_height - 0.01)
    env.close()


def test_the_training_env_refuses_max_steps_and_names_the_gym_keyword() -> None:
    with pytest.raises(TypeError, match="max_episode_steps"):
        gym.make("dexgrip/SkillTraining-v0", skill="lift", max_steps=10)
