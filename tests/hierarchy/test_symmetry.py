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
    assert g is not None and g.shared.all()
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


def test_other_headings() -> None:
    g = mirror_symmetry(HighLevelObserver(heading=270.0), OptionSet.hand_coded())
    assert g is not None and g.states[state(1, "q2_low")] == state(1, "q4_low")
    assert SKILLS[g.actions[SKILLS.index("rotate_y_pos")]] == "rotate_y_neg"
    assert g.states[state(1, "q1_low")] == state(1, "q1_low")
    assert mirror_symmetry(HighLevelObserver(heading=30.0), OptionSet.hand_coded()) is None


def test_learned_options_and_changed_settings_are_not_shared(make_agent_options) -> None:
    options = list(OptionSet.hand_coded())
    learned = make_agent_options()
    options[SKILLS.index("rotate_x_pos")] = learned[SKILLS.index("rotate_x_pos")]
    options[SKILLS.index("lift")] = learned[SKILLS.index("lift")]
    i = SKILLS.index("rotate_right")
    options[i] = dataclasses.replace(options[i], max_steps=options[i].max_steps + 6)
    g = mirror_symmetry(HighLevelObserver(), OptionSet(options))
    assert g is not None
    off = {SKILLS[a] for a in np.flatnonzero(~g.shared)}
    assert off == {"lift", "rotate_x_pos", "rotate_x_neg", "rotate_right", "rotate_left"}
    options[i] = dataclasses.replace(options[i], initiation="held")  # its mirror: "top"
    assert mirror_symmetry(HighLevelObserver(), OptionSet(options)) is None


@pytest.mark.parametrize("seed", [0, 1])
def test_hand_coded_gaits_from_mirrored_orientations_end_in_mirrored_states(seed: int) -> None:
    """The physics behind the symmetry: the ball (w, x, y, z) mirrored in the x-z plane is
    (w, -x, y, -z); lift and three random options, then their mirror images."""
    env = OrientEnv(OptionSet.hand_coded())
    g = mirror_symmetry(env.observer, env.option_set)
    assert g is not None
    rng = np.random.default_rng(seed)
    for trial in range(3):
        quat = random_quat(rng)
        plan = [SKILLS.index("lift"), *rng.integers(1, 7, size=3).tolist()]
        runs = []
        for ball, actions in ((quat, plan), (quat * [1, -1, 1, -1], g.actions[plan])):
            obs, _ = env.reset(seed=trial, options={"start": "rest", "ball_quat": ball})
            seen = [(int(obs), env._hl.elevation, env._hl.azimuth, env._hl.heading_error)]
            for action in actions:
                if not env.action_mask()[action]:
                    continue
                obs, _, terminated, truncated, _ = env.step(int(action))
                seen.append((int(obs), env._hl.elevation, env._hl.azimuth, env._hl.heading_error))
                if terminated or truncated:
                    break
            runs.append(seen)
        assert len(runs[0]) == len(runs[1]) > 1
        for mine, image in zip(*runs, strict=True):
            assert g.states[mine[0]] == image[0]
            assert image[1] == pytest.approx(mine[1], abs=1.0)  # elevation, deg
            assert abs((image[2] + mine[2] + 180.0) % 360.0 - 180.0) < 1.0  # azimuth -> -azimuth
            assert image[3] == pytest.approx(-mine[3], abs=1.0)  # heading error -> -error
    env.close()


def test_the_training_config_switches_the_symmetry() -> None:
    from dexgrip.training.hierarchical import (
        OrientTrainingConfig,
        make_orient_agent,
        make_orient_env,
    )

    env = make_orient_env(None, OrientTrainingConfig())
    on = make_orient_agent(env, OrientTrainingConfig())
    off = make_orient_agent(env, OrientTrainingConfig(symmetry=False))
    assert len(on.symmetries) == 1 and on.symmetries[0].shared.all()
    assert off.symmetries == ()
    assert "symmetries" in on.hyperparameters() and "symmetries" not in off.hyperparameters()
    env.close()
