"""MujocoBackend: interface contract and bad input (issue 2)."""

from __future__ import annotations

import numpy as np
import pytest

import dexgrip
from dexgrip.backends import Backend, GripperState, MujocoBackend, SensorNoise


@pytest.fixture
def backend() -> MujocoBackend:
    with MujocoBackend() as b:
        yield b


def test_is_a_backend_with_derived_timing(backend: MujocoBackend) -> None:
    assert isinstance(backend, Backend)
    assert backend.control_period == pytest.approx(backend.substeps * backend.model.opt.timestep)
    assert backend.actor_low.shape == backend.actor_high.shape == (12,)


def test_advance_moves_time_by_one_control_period(backend: MujocoBackend) -> None:
    s0 = backend.reset("rest")
    s1 = backend.advance()
    assert isinstance(s1, GripperState)
    assert s1.time - s0.time == pytest.approx(backend.control_period)
    assert (s0.step, s1.step) == (0, 1)


def test_command_clips_and_returns_what_was_sent(backend: MujocoBackend) -> None:
    sent = backend.command(np.full(12, 10.0))
    np.testing.assert_array_equal(sent, backend.actor_high)
    state = backend.advance()
    np.testing.assert_array_equal(state.actor_targets, backend.actor_high)


def test_actuators_follow_commands(backend: MujocoBackend) -> None:
    backend.reset("rest")
    target = (backend.actor_low + backend.actor_high) / 2
    backend.command(target)
    for _ in range(3):
        state = backend.advance()
    np.testing.assert_allclose(state.actor_positions, target, atol=0.03)


@pytest.mark.parametrize(
    ("targets", "message"),
    [(np.zeros(11), "shape"), (np.full(12, np.nan), "NaN"), ([[0.0] * 12], "shape")],
)
def test_bad_targets_raise_and_change_nothing(
    backend: MujocoBackend, targets: object, message: str
) -> None:
    before = backend.data.ctrl.copy()
    with pytest.raises(ValueError, match=message):
        backend.command(targets)
    np.testing.assert_array_equal(backend.data.ctrl, before)


def test_unknown_posture_scene_and_file() -> None:
    with MujocoBackend() as b, pytest.raises(ValueError, match="unknown posture 'up'.*rest"):
        b.reset("up")
    with pytest.raises(ValueError, match="unknown scene 'moon'.*upright"):
        MujocoBackend("moon")
    with pytest.raises(FileNotFoundError, match="nowhere.xml"):
        MujocoBackend(model_file="/nowhere.xml")
    with pytest.raises(ValueError, match="control_period"):
        MujocoBackend(control_period=0.201)
    with pytest.raises(ValueError, match="SensorNoise.height"):
        SensorNoise(height=-1.0)


def test_substeps_set_the_timestep() -> None:
    with MujocoBackend(control_period=0.2, substeps=100) as b:
        assert b.model.opt.timestep == pytest.approx(0.002)


def test_ball_quat_reset_turns_the_logo(backend: MujocoBackend) -> None:
    q = dexgrip.rotations.euler_to_quat([0.0, np.pi / 2, 0.0])
    backend.reset("grasp", ball_quat=q)
    logo = backend.data.site("logo").xpos - backend.ground_truth().ball_position
    np.testing.assert_allclose(logo / np.linalg.norm(logo), [1, 0, 0], atol=1e-6)
    for bad in ([0, 0, 0, 0], [np.nan, 1, 0, 0], [1, 0, 0]):
        with pytest.raises(ValueError, match="ball_quat"):
            backend.reset("grasp", ball_quat=bad)
    backend.reset("grasp", ball_quat=[1e200, 0.0, 0.0, 0.0])  # huge but finite: normalised
    np.testing.assert_allclose(backend.read().ball_quat, [1, 0, 0, 0], atol=1e-12)


def test_a_zero_imu_quaternion_is_a_clear_error(backend: MujocoBackend) -> None:
    backend.reset("grasp")
    backend.data.sensordata[backend._imu_quat] = 0.0
    with pytest.raises(ValueError, match="zero quaternion"):
        backend.read()


def test_model_path_points_at_shipped_files() -> None:
    path = dexgrip.model_path()
    assert path.is_file() and path.name == "scene.xml"
    assert dexgrip.model_path("top_mounted").name == "scene_top_mounted.xml"
    assert isinstance(dexgrip.__version__, str) and dexgrip.__version__.count(".") == 2


def test_posture_targets_match_the_reset_without_moving(backend: MujocoBackend) -> None:
    backend.reset("rest")
    before = backend.data.qpos.copy()
    targets = backend.posture_targets("grasp")
    np.testing.assert_array_equal(backend.data.qpos, before)
    np.testing.assert_allclose(targets, backend.reset("grasp").actor_targets)
    with pytest.raises(ValueError, match="unknown posture"):
        backend.posture_targets("fist")
