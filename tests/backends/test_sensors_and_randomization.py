"""Sensor profiles and domain randomisation of the simulated gripper (issue 19)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import dexgrip
from dexgrip.backends import (
    NOMINAL,
    SENSOR_PROFILES,
    MujocoBackend,
    PhysicsRanges,
    PhysicsSample,
    SensorProfile,
)
from dexgrip.backends.sensors import SensorModel
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.hierarchy import OptionSet, OrientEnv
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.rotations import quat_to_matrix
from dexgrip.training.truth import true_success

REALISTIC = SENSOR_PROFILES["realistic"]


def angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    """Rotation angle between two unit quaternions, rad."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q1, q2)))))


def test_realistic_imu_is_late_by_its_latency_at_its_rate() -> None:
    with MujocoBackend(sensors="realistic", seed=0) as b:
        b.reset("grasp", seed=1)
        ages = []
        for _ in range(20):
            state = b.advance()
            ages.append(state.time - state.imu_time)
        interval = 1.0 / REALISTIC.imu_rate
        # a dropped sample makes the delivered one one interval older, never younger
        assert min(ages) == pytest.approx(REALISTIC.imu_latency, abs=1e-6)
        assert max(ages) <= REALISTIC.imu_latency + 4 * interval + 1e-6


def test_imu_orientation_noise_has_its_profile_spread_and_the_gyro_its_own() -> None:
    sigma, gyro_sigma = 0.01, 0.02
    profile = SensorProfile(imu_rate=50.0, imu_noise=sigma, gyro_noise=gyro_sigma)
    model = SensorModel(profile, np.random.default_rng(0))
    truth = np.array([math.cos(0.3), math.sin(0.3), 0.0, 0.0])
    model.begin(np.random.default_rng(1), 0.0, truth, np.zeros(3), np.zeros(3))
    angles, gyros = [], []
    for k in range(1, 2001):
        model.record_imu(k * 0.02, truth, np.zeros(3), np.zeros(3))
        if k % 5 == 0:  # read every fifth sample: the four before it are never delivered
            sample = model.imu_reading(k * 0.02)
            assert sample.time == pytest.approx(k * 0.02)
            assert np.linalg.norm(sample.quat) == pytest.approx(1.0)
            angles.append(angle_between(sample.quat, truth))
            gyros.append(sample.gyro)
    # the angle of a rotation vector with N(0, sigma) per axis: mean square 3 sigma^2
    assert math.sqrt(np.mean(np.square(angles))) == pytest.approx(math.sqrt(3) * sigma, rel=0.1)
    assert np.std(gyros) == pytest.approx(gyro_sigma, rel=0.1)


def test_imu_reading_is_the_truth_turned_by_the_heading_error_then_the_noise() -> None:
    """Every reading against the model written out: each sample draws its yaw walk, noise,
    gyro and accelerometer errors and its loss in this order; the reading is the newest
    sample not lost, its true quaternion turned by the heading error, then by the noise."""
    from dexgrip.backends.sensors import _small_rotation, _z_turn
    from dexgrip.rotations import quat_multiply

    p = SensorProfile(
        imu_rate=50.0, imu_noise=0.02, imu_dropout=0.3, yaw_drift=0.05, yaw_drift_walk=0.01,
        gyro_noise=0.01, accel_noise=0.05,
    )  # fmt: skip
    model, rng = SensorModel(p, np.random.default_rng(0)), np.random.default_rng(3)
    truth = [np.array([math.cos(0.01 * k), 0.0, math.sin(0.01 * k), 0.0]) for k in range(400)]
    model.begin(np.random.default_rng(3), 0.0, truth[0], np.zeros(3), np.zeros(3))
    yaw_rate, yaw, expected = rng.normal(0.0, p.yaw_drift), 0.0, None
    for k in range(400):
        if k:
            model.record_imu(0.02 * k, truth[k], np.zeros(3), np.zeros(3))
            yaw_rate += rng.normal(0.0, p.yaw_drift_walk * math.sqrt(0.02))
        yaw += yaw_rate * (0.02 if k else 0.0)
        noise, gyro = rng.normal(0.0, p.imu_noise, 3), rng.normal(0.0, p.gyro_noise, 3)
        rng.normal(0.0, p.accel_noise, 3)
        if rng.random() >= p.imu_dropout or expected is None:
            q = quat_multiply(_small_rotation(noise), quat_multiply(_z_turn(yaw), truth[k]))
            expected = (q / np.linalg.norm(q), gyro)
        if k % 4 == 3:
            sample = model.imu_reading(0.02 * k)
            np.testing.assert_allclose(sample.quat, expected[0], rtol=0, atol=1e-15)
            np.testing.assert_allclose(sample.gyro, expected[1], rtol=0, atol=1e-15)


def test_imu_reports_an_old_orientation_while_the_ball_turns() -> None:
    profile = SensorProfile(imu_rate=50.0, imu_latency=0.2)  # one control period late
    env = SkillEnv("rotate_right", backend=MujocoBackend(sensors=profile, seed=0))
    env.reset(seed=0)
    history = []
    for _ in range(12):
        env.step(dexgrip.envs.pair_to_action(6, 2))
        history.append((env.backend.read().ball_quat, env.backend.ground_truth().ball_quat))
    # the reading now equals the truth one period ago, not now
    for (read_now, _), (_, truth_before) in zip(history[1:], history[:-1], strict=True):
        assert angle_between(read_now, truth_before) < math.radians(0.5)
    env.close()


def test_yaw_drift_turns_the_reading_about_the_vertical_only() -> None:
    profile = SensorProfile(yaw_drift=math.radians(2.0))
    with MujocoBackend(sensors=profile, seed=3) as b:
        b.reset("grasp", seed=4)
        for _ in range(25):
            state = b.advance()
        read = quat_to_matrix(state.ball_quat)
        truth = quat_to_matrix(b.ground_truth().ball_quat)
        # the same vertical component of every ball axis: a pure heading error
        np.testing.assert_allclose(read[2], truth[2], atol=1e-9)
        assert angle_between(state.ball_quat, b.ground_truth().ball_quat) > math.radians(0.1)


def test_ir_bias_is_constant_within_an_episode_and_new_per_episode() -> None:
    profile = SensorProfile(ir_bias=0.002)
    with MujocoBackend(sensors=profile, seed=0) as b:
        offsets = []
        for episode in range(3):
            b.reset("rest", seed=episode)
            errors = []
            for _ in range(3):
                state = b.advance()
                true = MujocoBackend().reset("rest").ball_height
                errors.append(state.ball_height - true)
            assert max(errors) - min(errors) < 1e-6
            offsets.append(errors[0])
        assert len({round(o, 6) for o in offsets}) == 3


def test_seeded_resets_repeat_the_sensor_errors_and_unseeded_ones_go_on() -> None:
    def readings(backend: MujocoBackend) -> list[np.ndarray]:
        out = []
        for seed in (5, None, 5):
            state = backend.reset("grasp", seed=seed)
            for _ in range(3):
                state = backend.advance()
            out.append(
                np.concatenate([state.actor_positions, state.ball_quat, [state.ball_height]])
            )
        return out

    first, second = (
        readings(MujocoBackend(sensors=REALISTIC)),
        readings(MujocoBackend(sensors=REALISTIC)),
    )
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(first[0], first[2])  # the same seed again
    assert not np.array_equal(first[0], first[1])  # no seed: the stream goes on


def test_encoders_are_quantised() -> None:
    with MujocoBackend(sensors="realistic", seed=0) as b:
        state = b.reset("grasp", seed=0)
        steps = state.actor_positions / REALISTIC.encoder_resolution
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)


def test_profiles_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="imu_dropout"):
        SensorProfile(imu_dropout=1.0)
    with pytest.raises(ValueError, match="ir_noise"):
        SensorProfile(ir_noise=float("nan"))
    with pytest.raises(ValueError, match="unknown sensor profile"):
        MujocoBackend(sensors="perfect")
    with pytest.raises(ValueError, match="unknown sensor profile keys"):
        MujocoBackend(sensors={"ir_nois": 0.1})


def test_randomize_writes_the_drawn_gripper_into_the_model() -> None:
    sample = PhysicsRanges().sample(np.random.default_rng(0))
    with MujocoBackend() as b:
        ball = b.model.body("ball").id
        tip = b.model.geom("finger1_tip_collision").id
        nominal_friction = b.model.geom_friction[tip].copy()
        nominal_kp = b.model.actuator_gainprm[0, 0]
        b.randomize(sample)
        b.reset("grasp")
        assert b.model.body_mass[ball] == pytest.approx(sample.ball_mass)
        np.testing.assert_allclose(b.model.body_ipos[ball], sample.ball_com_offset)
        assert b.model.geom_size[b.model.geom("ball_collision").id, 0] == sample.ball_radius
        assert b.model.geom_friction[tip, 0] == pytest.approx(
            nominal_friction[0] * sample.tip_friction
        )
        assert b.model.actuator_gainprm[0, 0] == pytest.approx(
            nominal_kp * sample.actuator_stiffness[0]
        )
        assert b.model.actuator_biasprm[0, 1] == pytest.approx(-b.model.actuator_gainprm[0, 0])
        assert abs(b.control_period - sample.control_period) <= b.model.opt.timestep / 2
        b.randomize(None)  # back to the nominal gripper
        assert b.model.body_mass[ball] == pytest.approx(0.1)
        assert b.model.geom_friction[tip, 0] == pytest.approx(nominal_friction[0])
        assert b.control_period == pytest.approx(0.2)


def test_a_larger_ball_rests_on_its_seat_rather_than_in_it() -> None:
    with MujocoBackend() as b:
        nominal = b.reset("rest").ball_height
        b.randomize(PhysicsSample(ball_radius=0.0405))
        b.reset("rest")
        for _ in range(5):
            state = b.advance()
        assert state.ball_height == pytest.approx(nominal, abs=2e-4)  # underside on the pads
        assert b.warnings() == {}


def test_every_reset_draws_a_new_gripper_reproducibly_from_the_seed() -> None:
    def draws(seed: int) -> list[dict]:
        env = gym.make("dexgrip/Skill-v0", skill="rotate_right", randomize=True)
        out = [env.reset(seed=seed)[1]["physics"]]
        out += [env.reset()[1]["physics"] for _ in range(2)]
        env.close()
        return out

    a, b, c = draws(5), draws(5), draws(6)
    assert a == b and a != c
    assert a[0] != a[1]  # a new gripper per episode
    low, high = PhysicsRanges().ball_mass
    assert all(low <= d["ball_mass"] <= high for d in a)


def test_info_reports_the_physics_only_when_randomised() -> None:
    nominal = SkillEnv("lift")
    _, info = nominal.reset(seed=3)
    assert "physics" not in info
    fixed = SkillEnv("lift", randomize=NOMINAL)
    _, info2 = fixed.reset(seed=3)
    assert info2["physics"]["ball_mass"] == pytest.approx(0.1)
    nominal.close()
    fixed.close()


def test_randomisation_needs_a_backend_that_supports_it() -> None:
    class Plain(MujocoBackend):
        supports_randomization = False

    with pytest.raises(ValueError, match="cannot be randomised"):
        SkillEnv("lift", backend=Plain(), randomize=True)
    with pytest.raises(ValueError, match="unknown randomisation keys"):
        SkillEnv("lift", randomize={"ball_weight": (0.1, 0.2)})
    with pytest.raises(ValueError, match="ball_mass"):
        PhysicsRanges(ball_mass=(0.2, 0.1))


def test_pushes_move_the_ball_without_a_preferred_direction() -> None:
    def ball_path(sample: PhysicsSample) -> tuple[np.ndarray, list[np.ndarray]]:
        with MujocoBackend(seed=0) as b:
            b.randomize(sample)
            b.reset("grasp", seed=0)
            path, pushes = [], []
            for _ in range(30):
                b.advance()
                path.append(b.ground_truth().ball_position)
                pushes.append(b._push.copy())
            assert b.ground_truth().tip_contacts >= 3  # still held
            return np.array(path), pushes

    still, _ = ball_path(PhysicsSample())
    pushed, forces = ball_path(PhysicsSample(push_rate=50.0, push_force=0.2))
    assert np.abs(pushed - still).max() > 1e-5  # the pushes moved the held ball (tens of µm)
    forces = np.array(forces)
    np.testing.assert_allclose(np.linalg.norm(forces, axis=1), 0.2)
    assert np.linalg.norm(forces.mean(axis=0)) < 0.1  # no net push in any direction


def test_a_slow_imu_still_delivers_new_samples() -> None:
    for rate in (2.0, 5.0, 50.0):
        with MujocoBackend(sensors=SensorProfile(imu_rate=rate), seed=0) as b:
            b.reset("grasp", seed=0)
            times = [b.advance().imu_time for _ in range(10)]
            assert times[-1] > 2.0 - 1.0 / rate - 1e-6  # ten 0.2 s periods: 2 s
            gaps = np.diff(sorted(set(times)))
            np.testing.assert_allclose(gaps, max(1.0 / rate, 0.2), atol=1e-6)


def test_ir_height_does_not_depend_on_the_ball_orientation() -> None:
    with MujocoBackend() as b:
        heights = {
            b.reset("rest", ball_quat=q).ball_height
            for q in ([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.7071, 0, 0.7071, 0])
        }
        assert max(heights) - min(heights) < 1e-9  # the visual logo never meets the ray


def test_noisy_ir_does_not_turn_a_held_lift_into_a_drop() -> None:
    env = SkillEnv("lift", backend=MujocoBackend(sensors="realistic", seed=0))
    gait = dexgrip.envs.scripted.HandCodedSkill("lift")
    false_drops = 0
    for episode in range(10):
        env.reset(seed=episode)
        gait.reset()
        for _ in range(20):
            *_, info = env.step(gait.act())
            if info["dropped"] and not env.backend.ground_truth().touching_floor:
                false_drops += 1
    assert false_drops == 0
    env.close()


def test_declared_success_is_true_success_under_realistic_sensors() -> None:
    env = OrientEnv(OptionSet.hand_coded(), sensors="realistic")
    policy = QuadrantRulePolicy()
    declared = truly = 0
    for episode in range(8):
        obs, info = env.reset(seed=episode)
        done, actions = False, 0
        while not done and actions < 50:
            obs, _, done, _, info = env.step(policy.act(obs))
            actions += 1
        declared += int(info["success"])
        truly += int(bool(info["success"] and true_success(env)))
    assert declared >= 7 and truly == declared
    env.close()


def test_no_success_is_declared_while_the_ball_rolls() -> None:
    """A reading 40 ms old while the ball turns at 260 deg/s is 10 deg off: the goal read then
    is no success until the IMU says the ball is still."""
    env = OrientEnv(OptionSet.hand_coded(), still_rate=30.0)
    env.reset(seed=0)
    goal = env.observer.observe(0.09, np.zeros(3))
    env._observe(0.09, np.zeros(3), np.radians([0.0, 260.0, 0.0]))
    assert env.observer.success(goal) and not env._success(goal)
    env._observe(0.09, np.zeros(3), np.radians([0.0, 5.0, 0.0]))
    assert env._success(goal)
    with pytest.raises(ValueError, match="still_rate"):
        OrientEnv(OptionSet.hand_coded(), still_rate=float("nan"))
    env.close()
