"""One test battery over every registered skill env (issue 3)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dexgrip
from dexgrip.envs.skill_env import SkillEnv

SKILLS = dexgrip.SKILLS


@pytest.fixture(params=SKILLS)
def skill(request: pytest.FixtureRequest) -> str:
    return request.param


def make(skill: str, **kwargs: object) -> gym.Env:
    return gym.make("dexgrip/Skill-v0", skill=skill, **kwargs)


@pytest.mark.parametrize("obs_mode", ["discrete", "continuous"])
def test_check_env(skill: str, obs_mode: str) -> None:
    env = make(skill, obs_mode=obs_mode)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_and_truncation(skill: str) -> None:
    env = make(skill)
    assert env.action_space == gym.spaces.Discrete(49)
    assert env.observation_space == gym.spaces.MultiDiscrete([5] * 12)
    assert env.spec.max_episode_steps == 100
    cont = make(skill, obs_mode="continuous")
    assert cont.observation_space.shape == (12,) and cont.observation_space.dtype == np.float32
    env.close()
    cont.close()


def test_same_seed_same_trajectory_and_random_start(skill: str) -> None:
    def rollout(seed: int) -> tuple[list[np.ndarray], list[float], np.ndarray]:
        env = make(skill)
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        q0 = info["ball_quat"]
        out, rewards = [obs], []
        for _ in range(15):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(obs)
            rewards.append(r)
            if term or trunc:
                break
        env.close()
        return out, rewards, q0

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True))
    assert a[1] == b[1]
    assert not np.allclose(a[2], c[2])  # the ball's start orientation comes from the seed


def test_reward_is_the_sum_of_its_terms_and_info_is_complete(skill: str) -> None:
    env = make(skill)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(10):
        _, reward, term, trunc, info = env.step(env.action_space.sample())
        assert reward == sum(info["reward_terms"].values())
        for key in (
            "height",
            "ball_quat",
            "ball_euler",
            "angle_change",
            "dropped",
            "touching_bottom",
        ):
            assert key in info
        assert np.isfinite(reward)
        if term or trunc:
            break
    env.close()


def test_random_actions_are_healthy(skill: str) -> None:
    env = make(skill)
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(40):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if term or trunc:
            env.reset()
    assert env.unwrapped.backend.warnings() == {}
    env.close()


def test_reward_1_values() -> None:
    env = SkillEnv("rotate_left", step_reward=0.25)
    _, info = env.reset(seed=0)
    assert info["height"] >= env.lift_height  # starts held
    _, reward, _, _, info = env.step(48)  # pause
    assert info["reward_terms"]["lifted"] == 0.25
    assert reward == pytest.approx(0.25 + info["angle_change"])
    lift = SkillEnv("lift")
    lift.reset(seed=0)
    _, reward, term, _, info = lift.step(48)
    assert reward == -1.0 and not term and info["touching_bottom"]
    env.close()
    lift.close()


def test_drop_terminates() -> None:
    env = SkillEnv("rotate_right")
    env.reset(seed=0)
    open_hand = dexgrip.envs.pair_to_action(4, 4)  # backward, backward
    for _ in range(10):
        _, reward, term, _, info = env.step(open_hand)
        if term:
            break
    assert term and info["dropped"] and reward == -1.0
    env.close()


def test_rgb_array_render() -> None:
    env = make("lift", render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # pragma: no cover - machine without GL
        pytest.skip(f"no OpenGL context here: {exc}")
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    env.close()


def test_async_vector_env() -> None:
    envs = gym.make_vec("dexgrip/Skill-v0", num_envs=2, vectorization_mode="async", skill="lift")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 12)
    obs, rewards, *_ = envs.step(np.array([48, 0]))
    assert rewards.shape == (2,)
    envs.close()


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown skill 'spin'.*lift"):
        SkillEnv("spin")
    with pytest.raises(ValueError, match="unknown obs_mode 'pixels'.*discrete"):
        SkillEnv("lift", obs_mode="pixels")
    with pytest.raises(ValueError, match="lift_height=nan"):
        SkillEnv("lift", lift_height=float("nan"))
    with pytest.raises(ValueError, match="step_reward"):
        SkillEnv("lift", step_reward=-1.0)
    with pytest.raises(ValueError, match="render_mode"):
        SkillEnv("lift", render_mode="ascii")
    with pytest.raises(ValueError, match="lateral mode"):
        SkillEnv("lift", lateral_modes=("twist", "wiggle"))
    with pytest.raises(ValueError, match="max_episode_steps|positive|negative"):
        gym.make(
            "dexgrip/Skill-v0", skill="lift", max_episode_steps=-5
        )  # (-1 is Gymnasium's "no limit")
    env = SkillEnv("lift")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete"):
        env.step(49)
    env.close()


class NanImu(dexgrip.backends.MujocoBackend):
    """Every second reading's IMU quaternion is NaN (a Bluetooth dropout)."""

    def read(self):
        state = super().read()
        if state.step % 2 == 1:
            object.__setattr__(state, "ball_quat", np.full(4, np.nan))
        return state


class BadImu(dexgrip.backends.MujocoBackend):
    """Every second reading's IMU quaternion is ``bad`` (a broken backend, not a dropout)."""

    bad = np.zeros(4)

    def read(self):
        state = super().read()
        if state.step % 2 == 1:
            object.__setattr__(state, "ball_quat", self.bad.copy())
        return state


@pytest.mark.parametrize("bad", [np.zeros(4), np.zeros(3)])
def test_a_zero_or_malformed_quaternion_is_an_error_not_a_glitch(bad: np.ndarray) -> None:
    backend = BadImu()
    backend.bad = bad
    env = SkillEnv("rotate_left", backend=backend)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="quaternion"):
        env.step(48)
    env.close()


def test_imu_glitch_gives_no_turn_and_no_crash() -> None:
    env = SkillEnv("rotate_left", backend=NanImu())
    env.reset(seed=0)
    for _ in range(4):
        _, reward, _, _, info = env.step(48)
        assert np.isfinite(reward)
        if not np.isfinite(info["ball_quat"]).all():
            assert info["angle_change"] == 0.0
    env.close()


def test_lower_that_loses_the_ball_has_fallen() -> None:
    import mujoco

    env = SkillEnv("lower")
    env.reset(seed=0)
    b = env.backend
    b.data.qpos[b._ball_qadr : b._ball_qadr + 3] = [0.5, 0.5, 0.04]  # off the hand
    mujoco.mj_forward(b.model, b.data)
    _, reward, term, _, info = env.step(48)
    assert term and info["dropped"] and reward == info["reward_terms"]["fall"] == -1.0
    env.close()


# --- the top-mounted scene: the IR looks down at a hanging ball ----------------------------
TOP_HAND_Z = 0.2  # m: below this (world z) the ball has left the top-mounted hand


@pytest.mark.parametrize("skill", ["rotate_right", "rotate_x_pos"])
def test_top_mounted_gait_holds_without_a_false_drop(skill: str) -> None:
    from dexgrip.envs.scripted import HandCodedSkill

    env = gym.make("dexgrip/Skill-v0", skill=skill, scene="top_mounted")
    inner = env.unwrapped
    assert inner.backend.scene == "top_mounted" and inner.lift_sign == -1
    gait = HandCodedSkill(skill)
    obs, _ = env.reset(seed=0)
    turned = 0.0
    for _ in range(20):
        obs, _, term, _, info = env.step(gait.act(obs))
        assert not term and not info["dropped"], info["height"]
        assert info["reward_terms"]["lifted"] == 0.1  # in the hand all along
        turned += info["angle_change"]
    assert inner.backend.ground_truth().ball_position[2] > TOP_HAND_Z
    if skill == "rotate_right":  # the twist carries over to the hanging ball (the tilts do not)
        assert turned > 10.0  # deg
    env.close()


def test_top_mounted_drop_is_reported_when_the_ball_leaves_the_hand() -> None:
    env = SkillEnv("rotate_right", scene="top_mounted")
    open_hand = dexgrip.envs.pair_to_action(4, 4)  # backward, backward
    env.reset(seed=0)
    steps = 0
    while steps < 10:
        _, reward, term, _, info = env.step(open_hand)
        steps += 1
        if term:
            break
    assert term and info["dropped"] and reward == -1.0
    assert env.backend.ground_truth().ball_position[2] < TOP_HAND_Z  # truly gone
    assert steps > 1  # not on the first step
    env.close()


def test_scene_and_threshold_errors() -> None:
    from dexgrip.backends import MujocoBackend

    with MujocoBackend() as b, pytest.raises(ValueError, match="scene='top_mounted'.*upright"):
        SkillEnv("lift", backend=b, scene="top_mounted")
    with pytest.raises(ValueError, match="lift_height must lie below bottom_height"):
        SkillEnv("lift", scene="top_mounted", lift_height=0.12)  # past the support: reversed
    with pytest.raises(ValueError, match="lift_height must lie above bottom_height"):
        SkillEnv("lift", lift_height=0.07)
    with pytest.raises(ValueError, match="drop_margin"):
        SkillEnv("lift", drop_margin=0.01)
