"""The mirror symmetry of the high-level task (issue 6): its maps, and the physics behind it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dexgrip.constants import SKILLS
from dexgrip.hierarchy.observation import N_STATES, ORIENTATION_STATES, HighLevelObserver
from dexgrip.hierarchy.options import OptionSet
from dexgrip.hierarchy.orient_env import OrientEnv
from dexgrip.hierarchy.symmetry import mirror_symmetry
from dexgrip.rotations import random_quat


def state(height: int, orientation: str) -> int:
    return height * len(ORIENTATION_STATES) + ORIENTATION_STATES.index(orientation)


def test_the_mirror_of_heading_0_swaps_quadrants_1_and_3_and_the_x_tilts() -> None:
    g = mirror_symmetry(HighLevelObserver(), OptionSet.hand_coded())
    assert g is not None
    for a, b in (("q1_low", "q3_low"), ("q3_high", "q1_high"), ("top_ccw", "top_cw")):
        for h in range(3):
            assert g.states[state(h, a)] == state(h, b)
    for fixed in ("q2_low", "q4_high", "top_ok"):
        assert g.states[state(1, fixed)] == state(1, fixed)
    image = {SKILLS[a]: SKILLS[b] for a, b in enumerate(g.actions)}
    assert image["rotate_x_pos"] == "rotate_x_neg" and image["rotate_right"] == "rotate_left"
    assert [image[s] for s in ("lift", "rotate_y_pos", "rotate_y_neg", "lower")] == [
        "lift",
        "rotate_y_pos",
        "rotate_y_neg",
        "lower",
    ]
    assert (g.states[g.states] == np.arange(N_STATES)).all()  # a mirror undoes itself


def test_only_headings_on_the_seats_mirror_plane_have_a_mirror() -> None:
    """The seat's pads are symmetric about the x-z plane only."""
    g = mirror_symmetry(HighLevelObserver(heading=180.0), OptionSet.hand_coded())
    assert g is not None and g.states[state(1, "q1_low")] == state(1, "q3_low")
    for heading in (90.0, 270.0, 30.0):
        assert mirror_symmetry(HighLevelObserver(heading=heading), OptionSet.hand_coded()) is None


def test_no_mirror_with_a_learned_option_or_unequal_settings(make_agent_options) -> None:
    """A learned option leaves a posture that is not mirrored, so one is enough to lose it."""
    options = list(OptionSet.hand_coded())
    options[SKILLS.index("lift")] = make_agent_options()[SKILLS.index("lift")]
    assert mirror_symmetry(HighLevelObserver(), OptionSet(options)) is None
    options = list(OptionSet.hand_coded())
    i = SKILLS.index("rotate_right")
    options[i] = dataclasses.replace(options[i], max_steps=options[i].max_steps + 6)
    assert mirror_symmetry(HighLevelObserver(), OptionSet(options)) is None
    options[i] = dataclasses.replace(options[i], max_steps=options[i].max_steps - 6)
    assert mirror_symmetry(HighLevelObserver(), OptionSet(options)) is not None


def _run_mirrored(env: OrientEnv, g, start: str, quat: np.ndarray, plan: list[int], seed: int):
    """The high-level states (index, elevation, azimuth, heading error) of ``plan`` from
    ``quat``, and of the mirrored plan from the mirrored ball (w, x, y, z) -> (w, -x, y, -z)."""
    runs = []
    for ball, actions in ((quat, plan), (quat * [1, -1, 1, -1], g.actions[plan])):
        obs, _ = env.reset(seed=seed, options={"start": start, "ball_quat": ball})
        seen = [(int(obs), env._hl.elevation, env._hl.azimuth, env._hl.heading_error)]
        for action in actions:
            if not env.action_mask()[action]:
                continue
            obs, _, terminated, truncated, _ = env.step(int(action))
            seen.append((int(obs), env._hl.elevation, env._hl.azimuth, env._hl.heading_error))
            if terminated or truncated:
                break
        runs.append(seen)
    return runs


def _assert_mirrored(g, runs) -> None:
    assert len(runs[0]) == len(runs[1]) > 1
    for mine, image in zip(*runs, strict=True):
        assert g.states[mine[0]] == image[0]
        assert image[1] == pytest.approx(mine[1], abs=1e-3)  # elevation, deg
        if mine[1] < 89.9:  # straight up has no azimuth
            assert abs((image[2] + mine[2] + 180.0) % 360.0 - 180.0) < 1e-3  # -> -azimuth
        assert image[3] == pytest.approx(-mine[3], abs=1e-3)  # heading error -> -error


@pytest.mark.parametrize("seed", [0, 1])
def test_tilts_from_mirrored_orientations_end_in_mirrored_states(seed: int) -> None:
    """The physics behind the symmetry: lift from the seat and three random tilts, then
    their mirror images (measured: equal to ~1e-8 deg)."""
    env = OrientEnv(OptionSet.hand_coded())
    g = mirror_symmetry(env.observer, env.option_set)
    assert g is not None
    rng = np.random.default_rng(seed)
    for trial in range(3):
        plan = [SKILLS.index("lift"), *rng.integers(1, 5, size=3).tolist()]
        _assert_mirrored(g, _run_mirrored(env, g, "rest", random_quat(rng), plan, trial))
    env.close()


@pytest.mark.parametrize(
    ("heading", "yaw", "states"), [(0.0, 50.0, 2), (0.0, -120.0, 4), (180.0, 60.0, 4)]
)
def test_twists_and_lower_on_top_end_in_mirrored_states(
    heading: float, yaw: float, states: int
) -> None:
    """Held with the target up and the heading off by ``yaw`` deg: a twist each way, then
    lower, and their mirror images (from 50 deg the first twist reaches the goal). The
    wanted heading 180 lies in the same mirror plane."""
    env = OrientEnv(OptionSet.hand_coded(), heading=heading)
    g = mirror_symmetry(env.observer, env.option_set)
    assert g is not None
    half = np.radians(yaw) / 2
    quat = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    plan = [SKILLS.index(s) for s in ("rotate_right", "rotate_left", "lower")]
    runs = _run_mirrored(env, g, "grasp", quat, plan, 3)
    assert ORIENTATION_STATES[runs[0][0][0] % len(ORIENTATION_STATES)].startswith("top")
    assert len(runs[0]) == states
    _assert_mirrored(g, runs)
    env.close()


def test_the_training_config_switches_the_symmetry(make_agent_options) -> None:
    from dexgrip.training.hierarchical import (
        OrientTrainingConfig,
        make_orient_agent,
        make_orient_env,
    )

    env = make_orient_env(None, OrientTrainingConfig())
    on = make_orient_agent(env, OrientTrainingConfig())
    off = make_orient_agent(env, OrientTrainingConfig(symmetry=False))
    assert len(on.symmetries) == 1 and off.symmetries == ()
    options = list(OptionSet.hand_coded())
    options[0] = make_agent_options()[0]  # a learned lift
    learned = make_orient_env(OptionSet(options), OrientTrainingConfig())
    assert make_orient_agent(learned, OrientTrainingConfig()).symmetries == ()
    learned.close()
    assert "symmetries" in on.hyperparameters() and "symmetries" not in off.hyperparameters()
    env.close()
