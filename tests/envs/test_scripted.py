"""The hand-coded skills prove the model and action set can do every skill (issue 3)."""

from __future__ import annotations

import numpy as np
import pytest

from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.rotations import quat_to_matrix

#: Horizontal direction the logo starts in for each tilt skill: the side it must turn up.
TILT_START = {
    "rotate_x_pos": (0.0, 1.0, 0.0),
    "rotate_y_pos": (-1.0, 0.0, 0.0),
    "rotate_x_neg": (0.0, -1.0, 0.0),
    "rotate_y_neg": (1.0, 0.0, 0.0),
}


def logo_horizontal_towards(direction: tuple[float, float, float]) -> np.ndarray:
    """Quaternion that turns the ball's +z logo by 90 deg to point along ``direction``."""
    axis = np.cross([0.0, 0.0, 1.0], direction)
    axis /= np.linalg.norm(axis)
    return np.concatenate(([np.cos(np.pi / 4)], np.sin(np.pi / 4) * axis))


def run(skill: str, steps: int = 100, **reset_options: object) -> list[dict]:
    env = SkillEnv(skill)
    policy = HandCodedSkill(skill)
    obs, info = env.reset(seed=0, options=reset_options or None)
    policy.reset()
    infos = [info]
    for _ in range(steps):
        obs, _, term, _, info = env.step(policy.act(obs))
        infos.append(info)
        if term:
            break
    env.close()
    return infos


def test_lift_raises_the_ball_above_gamma_and_holds_it() -> None:
    infos = run("lift")
    gamma = SkillEnv("lift").lift_height
    assert infos[0]["height"] < gamma
    assert len(infos) == 101  # no termination: never dropped
    assert all(i["height"] >= gamma for i in infos[12:])
    assert not any(i["dropped"] for i in infos)


def test_lower_sets_the_ball_down_without_a_drop() -> None:
    infos = run("lower")
    assert infos[-1]["touching_bottom"]
    assert not any(i["dropped"] for i in infos)
    assert len(infos) <= 15


@pytest.mark.parametrize("skill", ["rotate_right", "rotate_left"])
def test_z_rotations_turn_90_degrees_within_100_actions(skill: str) -> None:
    infos = run(skill)
    assert len(infos) == 101 and not any(i["dropped"] for i in infos)
    turned = np.cumsum([i["angle_change"] for i in infos])
    assert turned.max() >= 90.0


@pytest.mark.parametrize("skill", sorted(TILT_START))
def test_tilts_raise_the_target_point_45_degrees_within_100_actions(skill: str) -> None:
    infos = run(skill, ball_quat=logo_horizontal_towards(TILT_START[skill]))
    assert len(infos) == 101 and not any(i["dropped"] for i in infos)
    elevation = [np.degrees(np.arcsin(quat_to_matrix(i["ball_quat"])[2, 2])) for i in infos]
    assert abs(elevation[0]) < 1.0
    assert max(elevation) >= 45.0
