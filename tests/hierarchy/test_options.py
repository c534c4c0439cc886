"""Options and option sets: termination settings, files, errors (issue 6)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import dexgrip
from dexgrip.agents import SarsaLambda
from dexgrip.constants import N_ACTORS, actor_index
from dexgrip.envs.actions import ActionMapping, action_to_pair
from dexgrip.envs.levels import N_LEVELS
from dexgrip.envs.scripted import SCRIPTS
from dexgrip.hierarchy.homing import homing_action
from dexgrip.hierarchy.options import (
    SKILL_ACTION_SPACE,
    SKILL_OBSERVATION_SPACE,
    TILT_SKILLS,
    Option,
    OptionSet,
    OptionSetError,
    hand_coded_option,
)


def test_hand_coded_set_is_in_paper_order_with_cycle_aligned_stops() -> None:
    options = OptionSet.hand_coded()
    assert [o.skill for o in options] == list(dexgrip.SKILLS)
    lift, x_pos, right = options[0], options[1], options[5]
    assert lift.min_steps == len(SCRIPTS["lift"].prefix) and lift.quantum == 1
    assert x_pos.quantum == 6 and x_pos.max_steps == 36  # largest whole number of cycles <= 40
    assert right.quantum == 6 and right.max_steps == 36
    assert not x_pos.may_stop(5) and x_pos.may_stop(6)


def test_tilt_start_cycle_is_mirrored_and_stops_stay_cycle_aligned(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from dexgrip.envs import scripted

    four = ((6, 4), (1, 3), (5, 6), (2, 5))  # a 4-action tilt cycle (the gaits' earlier one)
    start = ((6, 4), (1, 6), (5, 3), (2, 5))
    gaits = scripted.tilt_scripts(four, start=start)
    assert gaits["rotate_x_neg"].prefix == start
    assert gaits["rotate_y_neg"].prefix == ((4, 6), (6, 1), (3, 5), (5, 2))  # roles swapped
    assert gaits["rotate_x_pos"].prefix == ((6, 4), (2, 6), (5, 3), (1, 5))  # mirror image
    monkeypatch.setitem(scripted.SCRIPTS, "rotate_x_neg", gaits["rotate_x_neg"])
    option = hand_coded_option("rotate_x_neg")
    assert (option.min_steps, option.quantum, option.max_steps) == (4, 4, 40)
    assert option.may_stop(4) and not option.may_stop(6) and option.may_stop(8)
    odd = scripted.Script(((6, 4), (5, 3)), four)
    monkeypatch.setitem(scripted.SCRIPTS, "rotate_x_neg", odd)
    with pytest.raises(ValueError, match=r"prefix \(2 actions\) is not a whole number"):
        hand_coded_option("rotate_x_neg")
    assert hand_coded_option("rotate_x_neg", quantum=2).quantum == 2  # the caller's choice
    with pytest.raises(ValueError, match="not closed: pair 2"):
        scripted.tilt_scripts(four, start=((6, 4), (5, 4)))


def test_round_trip_of_a_mixed_folder(tmp_path: Path, make_agent_options) -> None:
    options = list(make_agent_options())
    options[0] = hand_coded_option("lift")
    saved = OptionSet(options).save(tmp_path / "opts")
    loaded = OptionSet.load(saved)
    assert [o.source for o in loaded] == ["hand_coded"] + ["agent"] * 7
    assert loaded[1].max_steps == 8
    assert (loaded[0].min_steps, loaded[0].initiation) == (len(SCRIPTS["lift"].prefix), "down")
    assert loaded[2].initiation == "held" and not loaded[2].stop_at_home
    assert set(loaded.files) == set(dexgrip.SKILLS[1:])


def test_settings_and_both_observation_survive_a_round_trip(tmp_path: Path) -> None:
    from dexgrip.hierarchy.options import SKILL_BOTH_OBSERVATION_SPACE, Option

    agent = SarsaLambda(
        SKILL_BOTH_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    options = [hand_coded_option(s, quantum=2, max_steps=20) for s in dexgrip.SKILLS]
    options[2] = hand_coded_option("rotate_y_pos", stop_beside_top=75.5)
    options[5] = Option(
        "rotate_right", agent, observation="both", stop_at_home=True, quantum=2, home_at_end=True
    )
    saved = OptionSet(options).save(tmp_path / "opts")
    loaded = OptionSet.load(saved)
    assert loaded[5].observation == "both" and loaded[5].stop_at_home and loaded[5].quantum == 2
    assert loaded[5].home_at_end and not loaded[6].home_at_end
    assert loaded[1].quantum == 2 and loaded[1].max_steps == 20
    # the tilt gaits stop on top and step home; the other gaits do neither
    assert [o.stop_on_top for o in loaded] == [s in TILT_SKILLS for s in dexgrip.SKILLS]
    assert all(o.home_at_end for o in loaded if o.skill in TILT_SKILLS)
    beside = [o.stop_beside_top for o in loaded]
    assert beside == [90.0, 70.0, 75.5, 70.0, 70.0, 90.0, 90.0, 90.0]
    # a manifest written before home_at_end, stop_on_top and stop_beside_top existed loads
    # with them off (as it then ran)
    manifest = json.loads((saved / "manifest.json").read_text())
    for entry in manifest["options"]:
        del entry["home_at_end"], entry["stop_on_top"], entry["stop_beside_top"]
    (saved / "manifest.json").write_text(json.dumps(manifest))
    old = OptionSet.load(saved)
    assert not any(o.home_at_end or o.stop_on_top for o in old)
    assert all(o.stop_beside_top == 90.0 for o in old)


def _levels(**off: tuple[int, int]) -> np.ndarray:
    """Grasp-like levels (2, 3, 3 per finger) with ``actor=(finger, change)`` offsets."""
    levels = np.tile([2, 3, 3], 4)
    for name, (finger, change) in off.items():
        levels[actor_index(finger, name.rstrip("_0123456789"))] += change
    return levels


def test_homing_restores_the_grip_first_and_reaches_the_grasp_levels() -> None:
    home = _levels()
    deltas = ActionMapping("shift", "twist").deltas  # the x tilts' mapping
    assert homing_action(home, home, deltas) is None  # at home: nothing to do
    # pair 1 (fingers 1, 3) stretched and shifted, pair 2 (fingers 2, 4) swung forward
    levels = _levels(
        bend=(1, -1),
        bend_3=(3, -1),
        lateral=(1, 1),
        lateral_3=(3, -1),
        swing=(2, 1),
        swing_4=(4, 1),
    )
    first = homing_action(levels, home, deltas)
    assert action_to_pair(first) == (5, 4)  # bend pair 1 back (grip first), swing pair 2 back
    steps = 0
    while (action := homing_action(levels, home, deltas)) is not None:
        levels = np.clip(levels + deltas[action], 0, N_LEVELS - 1)
        steps += 1
    assert steps == 2 and (levels == home).all()
    # one finger of a pair off alone (finger 2's bend): no pair move undoes it, homing stops
    twist = ActionMapping("twist", "twist").deltas
    odd = _levels(lateral=(1, 1), lateral_3=(3, 1), bend=(2, 1), bend_4=(4, 0))
    while (action := homing_action(odd, home, twist)) is not None:
        odd = np.clip(odd + twist[action], 0, N_LEVELS - 1)
    assert np.abs(odd - home).sum() == 1 and odd[actor_index(2, "bend")] == 4


def test_saving_a_loaded_set_keeps_files_byte_identical(tmp_path: Path, make_agent_options) -> None:
    folder = make_agent_options().save(tmp_path / "opts")
    before = {p.name: p.read_bytes() for p in folder.glob("*.npz")}
    OptionSet.load(folder).with_termination(max_steps=12).save(folder)
    after = {p.name: p.read_bytes() for p in folder.glob("*.npz")}
    assert before == after


def test_missing_and_changed_files_name_the_file(tmp_path: Path, make_agent_options) -> None:
    folder = make_agent_options().save(tmp_path / "opts")
    (folder / "rotate_left.npz").unlink()
    with pytest.raises(OptionSetError, match="rotate_left.npz"):
        OptionSet.load(folder)
    folder = make_agent_options().save(tmp_path / "opts2")
    other = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.2, gamma=0.5, epsilon=0.1
    )
    other.save(folder / "lower.npz")
    with pytest.raises(OptionSetError, match=r"lower.npz.*SHA-256"):
        OptionSet.load(folder)


def test_bad_manifests(tmp_path: Path, make_agent_options) -> None:
    with pytest.raises(OptionSetError, match="no options manifest"):
        OptionSet.load(tmp_path)
    folder = make_agent_options().save(tmp_path / "opts")
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["format_version"] = 99
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="version 99.*reads version 1"):
        OptionSet.load(folder)
    manifest["format_version"] = 1
    manifest["options"] = manifest["options"][:-1]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="missing.*lower"):
        OptionSet.load(folder)
    (folder / "manifest.json").write_text("{not json")
    with pytest.raises(OptionSetError, match="corrupt manifest"):
        OptionSet.load(folder)
    folder = make_agent_options().save(tmp_path / "opts3")
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["options"][2]["max_steps"] = None
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match=r"manifest.json: option 'rotate_y_pos' has bad"):
        OptionSet.load(folder)
    manifest["options"][2]["max_steps"] = 8
    manifest["options"][3]["source"] = "magic"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="source 'magic'"):
        OptionSet.load(folder)


def _skill_agent(skill: str, seed: int) -> SarsaLambda:
    agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1, seed=seed
    )
    agent.labels["skill"] = skill  # as train_skill labels it
    return agent


def test_a_manifest_that_swaps_two_skills_agents_is_refused(tmp_path: Path) -> None:
    opts = OptionSet([Option(s, _skill_agent(s, i)) for i, s in enumerate(dexgrip.SKILLS)])
    folder = opts.save(tmp_path / "opts")
    assert OptionSet.load(folder)[3].policy.labels == {"skill": "rotate_x_neg"}
    path = folder / "manifest.json"
    good = json.loads(path.read_text())
    # the entries' files swapped, SHA-256 and all: every entry is consistent with its file
    swapped = json.loads(json.dumps(good))
    a, b = swapped["options"][3], swapped["options"][4]
    a["file"], b["file"], a["sha256"], b["sha256"] = b["file"], a["file"], b["sha256"], a["sha256"]
    path.write_text(json.dumps(swapped))
    with pytest.raises(OptionSetError, match=r"option 'rotate_x_neg' points at .*rotate_y_neg"):
        OptionSet.load(folder)
    # the files renamed too (names and hashes all agree): the agent's own label tells
    path.write_text(json.dumps(good))
    x, y = folder / "rotate_x_neg.npz", folder / "rotate_y_neg.npz"
    tmp = folder / "tmp.npz"
    x.rename(tmp)
    y.rename(x)
    tmp.rename(y)
    for entry in good["options"][3:5]:
        entry["sha256"] = hashlib.sha256((folder / entry["file"]).read_bytes()).hexdigest()
    path.write_text(json.dumps(good))
    with pytest.raises(
        OptionSetError,
        match=r"rotate_x_neg.npz: holds the agent of skill 'rotate_y_neg', but .*manifest.json "
        r"lists it as skill 'rotate_x_neg'",
    ):
        OptionSet.load(folder)
    with pytest.raises(ValueError, match="trained for skill 'lift'"):
        Option("lower", _skill_agent("lift", 0))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("until_state_change", "no", "until_state_change='no' must be true or false"),
        ("home_at_end", 1, "home_at_end=1 must be true or false"),
        ("max_steps", 1e12, r"max_steps=1000000000000\.0 must be a whole number"),
        ("max_steps", 40.5, "max_steps=40.5 must be a whole number"),
        ("max_steps", 10**12, "max_steps=1000000000000 is more than 1000"),
        ("max_steps", True, "max_steps=True must be a whole number"),
        ("quantum", "2", "quantum='2' must be a whole number"),
    ],
)
def test_manifest_settings_of_the_wrong_type_or_size_are_refused(
    tmp_path: Path, make_agent_options, key: str, value: object, match: str
) -> None:
    folder = make_agent_options().save(tmp_path / "opts")
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["options"][5][key] = value
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(
        OptionSetError, match=rf"manifest.json: option 'rotate_right' has bad settings .*{match}"
    ):
        OptionSet.load(folder)
    with pytest.raises((TypeError, ValueError), match=match):
        hand_coded_option("rotate_right", **{key: value})


def test_agent_for_other_spaces_is_refused(tmp_path: Path, make_agent_options) -> None:
    import gymnasium as gym

    folder = make_agent_options().save(tmp_path / "opts")
    wrong = SarsaLambda(
        gym.spaces.Discrete(5), SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    wrong.save(folder / "lift.npz")
    manifest = json.loads((folder / "manifest.json").read_text())
    sha = hashlib.sha256((folder / "lift.npz").read_bytes()).hexdigest()
    manifest["options"][0]["sha256"] = sha  # a consistent manifest for the wrong agent
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match=r"lift.npz.*cannot be used as skill 'lift'"):
        OptionSet.load(folder)


def test_option_refuses_an_agent_of_the_other_observation_mode() -> None:
    import gymnasium as gym

    from dexgrip.hierarchy.options import SKILL_BOTH_OBSERVATION_SPACE, Option

    both = SarsaLambda(
        SKILL_BOTH_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    with pytest.raises(ValueError, match="pass observation='both'"):
        Option("rotate_right", both)  # saving worked, loading failed, before the check
    measured = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    with pytest.raises(ValueError, match="pass observation='measured'"):
        Option("rotate_right", measured, observation="both")
    other = SarsaLambda(
        gym.spaces.Discrete(5), SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    with pytest.raises(ValueError, match="use a skill agent"):
        Option("lift", other)


def test_agent_entry_without_checksum_is_refused(tmp_path: Path, make_agent_options) -> None:
    folder = make_agent_options().save(tmp_path / "opts")
    manifest = json.loads((folder / "manifest.json").read_text())
    del manifest["options"][1]["sha256"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="option 'rotate_x_pos' has no SHA-256"):
        OptionSet.load(folder)


def test_bad_option_settings() -> None:
    with pytest.raises(ValueError, match="unknown skill"):
        hand_coded_option("spin")
    with pytest.raises(ValueError, match="min_steps"):
        hand_coded_option("lift", min_steps=50)
    with pytest.raises(OptionSetError, match="one option per skill"):
        OptionSet([hand_coded_option("lift")])


def test_initiation_sets_by_skill_and_twist_override(tmp_path: Path) -> None:
    options = OptionSet.hand_coded()
    assert [o.initiation for o in options] == [
        "down", "held", "held", "held", "held", "top", "top", "held"
    ]  # fmt: skip
    lift, tilt, twist = options[0], options[1], options[5]
    # (held, on_top) -> can start
    assert [lift.can_start(h, t) for h, t in ((False, False), (True, False), (True, True))] == [
        True, False, False
    ]  # fmt: skip
    assert [tilt.can_start(h, t) for h, t in ((False, False), (True, False), (True, True))] == [
        False, True, True
    ]  # fmt: skip
    assert [twist.can_start(h, t) for h, t in ((False, True), (True, False), (True, True))] == [
        False, False, True
    ]  # fmt: skip
    anywhere = options.with_termination(twist_initiation="held")
    assert [o.initiation for o in anywhere] == ["down"] + ["held"] * 7
    assert anywhere[6].can_start(True, False)
    loaded = OptionSet.load(anywhere.save(tmp_path / "opts"))
    assert [o.initiation for o in loaded] == ["down"] + ["held"] * 7
    with pytest.raises(ValueError, match="initiation='sideways'"):
        OptionSet.hand_coded(twist_initiation="sideways")


def test_hand_coded_options_made_with_another_gait_are_refused(tmp_path: Path) -> None:
    folder = OptionSet.hand_coded().save(tmp_path / "opts")
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text())
    twist = manifest["options"][5]
    assert twist["gait"]["cycle"] == [list(p) for p in SCRIPTS["rotate_right"].cycle]
    twist["gait"]["cycle"] = [[6, 7], [1, 7], [7, 2], [1, 6], [5, 1], [2, 7], [2, 7], [7, 5]]
    path.write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="'rotate_right' was saved with the gait cycle"):
        OptionSet.load(folder)
    del twist["gait"]  # a manifest from before gaits were recorded
    twist["quantum"], twist["max_steps"] = 8, 40  # the old 8-action twist's stops
    path.write_text(json.dumps(manifest))
    with pytest.raises(OptionSetError, match="stops every 8 steps, not at the end of today's 6"):
        OptionSet.load(folder)
    twist["quantum"], twist["max_steps"] = 6, 36
    path.write_text(json.dumps(manifest))
    assert OptionSet.load(folder)[5].quantum == 6
    with pytest.raises(ValueError, match="twist_initiation='down' is not one of"):
        OptionSet.hand_coded(twist_initiation="down")


def test_a_commanded_agent_is_fed_the_commanded_levels_and_keeps_its_view_when_saved(
    tmp_path: Path,
) -> None:
    """The commanded levels have the measured levels' space, so the view is the agent's label:
    an option of another view refuses the agent, and a saved set loads it with its view."""
    from dexgrip.hierarchy.options import agent_view
    from dexgrip.training.skill_trainer import label_agent

    agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    assert agent_view(agent) == "measured"  # unlabelled: its space says measured
    label_agent(agent, "rotate_right", "commanded")
    assert agent.labels == {"skill": "rotate_right", "observation": "commanded"}
    assert agent_view(agent) == "commanded"
    with pytest.raises(ValueError, match="trained on observation 'commanded'.*pass observation="):
        Option("rotate_right", agent)
    option = Option("rotate_right", agent, observation="commanded")
    measured = np.arange(N_ACTORS) % N_LEVELS
    commanded = (measured + 1) % N_LEVELS
    seen = option.policy_observation(measured, {"levels": commanded})
    np.testing.assert_array_equal(seen, commanded)
    options = list(OptionSet.hand_coded())
    options[5] = option
    loaded = OptionSet.load(OptionSet(options).save(tmp_path / "opts"))
    assert loaded[5].observation == "commanded"
    assert loaded[5].policy.labels["observation"] == "commanded"
    np.testing.assert_array_equal(
        loaded[5].policy_observation(measured, {"levels": commanded}), commanded
    )
    measured_agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    label_agent(measured_agent, "lift", "measured")  # a view its space tells: no label
    assert measured_agent.labels == {"skill": "lift"}
