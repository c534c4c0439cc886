"""Safe policy improvement over the gaits (issue 20, item 2): the SPIBB choice, the gait as a
policy of the commanded levels, and options that use them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dexgrip
from dexgrip.agents import QLambda
from dexgrip.envs.actions import PAUSE_ACTION, pair_to_action
from dexgrip.envs.levels import N_LEVELS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skills import skill_spec
from dexgrip.hierarchy.conservative import GaitBaseline, spibb_action
from dexgrip.hierarchy.options import (
    SKILL_ACTION_SPACE,
    SKILL_BOTH_OBSERVATION_SPACE,
    SKILL_OBSERVATION_SPACE,
    Option,
    OptionSet,
    hand_coded_option,
)
from dexgrip.training.config import PipelineConfig
from dexgrip.training.qualify import trial_in_context

GRASP = np.tile([2, 3, 3], 4)


def test_spibb_keeps_the_gait_where_its_action_is_thin_and_picks_the_best_supported_else() -> None:
    q = np.array([0.0, 5.0, 1.0, 9.0])
    # the gait's action (0) taken 2 < 3 times: the gait, whatever the others are worth
    assert spibb_action(q, np.array([2, 50, 50, 50]), 0, 3) == 0
    # taken 3 times: the best of the actions taken >= 3 times (3 is better but unsupported)
    assert spibb_action(q, np.array([3, 3, 8, 2]), 0, 3) == 1
    # the gait's value ties the best supported one: the gait
    assert spibb_action(np.array([5.0, 5.0, 1.0, 9.0]), np.array([3, 3, 8, 2]), 0, 3) == 0
    # ties between other supported actions: the lowest index
    assert spibb_action(np.array([0.0, 7.0, 7.0, 9.0]), np.array([4, 4, 4, 0]), 0, 3) == 1
    with pytest.raises(ValueError, match="min_visits"):
        spibb_action(q, np.array([1, 1, 1, 1]), 0, 0)


def _roll(levels: np.ndarray, action: int, skill: str) -> np.ndarray:
    return np.clip(levels + skill_spec(skill).mapping.deltas[action], 0, N_LEVELS - 1)


@pytest.mark.parametrize("skill", dexgrip.SKILLS)
@pytest.mark.parametrize("start", [GRASP, np.tile([1, 2, 4], 4)])
def test_a_followed_baseline_is_the_gait_action_for_action(skill: str, start: np.ndarray) -> None:
    baseline, gait, levels = GaitBaseline(skill), HandCodedSkill(skill), start.copy()
    for _ in range(2):  # a reset starts the gait again
        baseline.reset()
        gait.reset()
        for _ in range(30):
            action = baseline.action(levels)
            assert action == gait.act()
            baseline.advance(levels, action)
            levels = _roll(levels, action, skill)


@pytest.mark.parametrize("skill", ["rotate_x_pos", "rotate_right", "lift"])
def test_off_its_cycle_the_baseline_steps_back_to_it_and_goes_on_with_the_gait(skill: str) -> None:
    baseline, levels = GaitBaseline(skill), GRASP.copy()
    script = HandCodedSkill(skill).script
    n_phases = len(script.prefix) + len(script.cycle)
    rollout = [levels]
    for phase in range(n_phases):
        rollout.append(_roll(rollout[-1], script.action(phase), skill))
    for _ in range(3):  # follow the gait for three actions
        action = baseline.action(levels)
        baseline.advance(levels, action)
        levels = _roll(levels, action, skill)
    # a change: the option bends (or stretches) every finger where the gait does not
    deltas = skill_spec(skill).mapping.deltas
    grips = [a for a in range(49) if (deltas[a][2::3] != 0).all()]
    change = next(a for a in grips if a != baseline.action(levels))
    baseline.advance(levels, change)
    levels = _roll(levels, change, skill)
    on_cycle = [tuple(r) for r in rollout[:-1]]
    if tuple(levels) in on_cycle:  # the change landed on a phase: the gait goes on from it
        assert baseline.action(levels) == script.action(on_cycle.index(tuple(levels)))
        return
    for _ in range(12 * (N_LEVELS - 1)):  # homing: each step one level closer to the end
        if tuple(levels) in on_cycle:
            break
        action = baseline.action(levels)
        assert action != PAUSE_ACTION
        before = np.abs(levels - rollout[-1]).sum()
        baseline.advance(levels, action)
        levels = _roll(levels, action, skill)
        assert np.abs(levels - rollout[-1]).sum() < before
    phase = on_cycle.index(tuple(levels))
    assert baseline.action(levels) == script.action(phase)  # back in phase there


def _agent(seed: int = 0) -> QLambda:
    return QLambda(
        SKILL_BOTH_OBSERVATION_SPACE,
        SKILL_ACTION_SPACE,
        alpha=0.1,
        gamma=0.9,
        epsilon=0.1,
        seed=seed,
    )


def _counted_agent(seed: int = 0) -> QLambda:
    """An agent that took a few random actions in random states: its values prefer other
    actions than the gaits' everywhere it was, but nothing holds N = 5 samples."""
    agent, rng = _agent(seed), np.random.default_rng(seed)
    for _ in range(200):
        obs = rng.integers(0, N_LEVELS, 24)
        state, action = agent.indexer(obs), int(rng.integers(49))
        agent.count_visit(state, action)
        agent.table.add_one(agent.table.row(state), action, 10.0)
    return agent


def test_an_option_whose_data_never_supports_a_change_runs_exactly_as_its_gait() -> None:
    skill = "rotate_y_pos"
    gait = hand_coded_option(skill)
    drop = ("skill", "source", "gait", "min_visits")
    stops = {k: v for k, v in gait.settings().items() if k not in drop}
    conservative = Option(skill, _counted_agent(), **{**stops, "observation": "both"}, min_visits=5)
    gaits = list(OptionSet.hand_coded())
    with_it = OptionSet([conservative if o.skill == skill else o for o in gaits])
    a = trial_in_context(with_it, 6, seed=11, explore=0.3)
    b = trial_in_context(OptionSet(gaits), 6, seed=11, explore=0.3)
    assert a.runs[:, 2].sum() > 0  # the tilt ran
    np.testing.assert_array_equal(a.episodes.low_level_actions, b.episodes.low_level_actions)
    np.testing.assert_array_equal(a.actions, b.actions)


def test_run_min_visits_gives_the_learned_options_their_threshold() -> None:
    kwargs = PipelineConfig(min_visits=7).learned_option_kwargs("rotate_x_pos")
    option = Option("rotate_x_pos", _counted_agent(), **kwargs)
    assert option.min_visits == 7 and option.home_at_end and option.observation == "both"
    assert option.improvement is not None and option.improvement.min_visits == 7
    assert "min_visits" not in PipelineConfig().learned_option_kwargs("rotate_x_pos")


def test_a_state_left_the_gait_from_once_gets_the_gait_the_next_time() -> None:
    """Values that favour a two-step loop off the gait (both pairs well counted): the loop is
    taken once, then the gait's actions break it."""
    agent, skill = _agent(), "rotate_x_pos"
    bend, stretch = pair_to_action(5, 7), pair_to_action(6, 7)  # pair 1 bends, stretches
    gait = HandCodedSkill(skill).script.action(0)
    a_levels, b_levels = GRASP.copy(), _roll(GRASP, bend, skill)
    for levels, loop in ((a_levels, bend), (b_levels, stretch)):
        obs = np.concatenate([levels, levels])
        state = agent.indexer(obs)
        for action in {loop, gait, *range(49)}:  # every action well counted
            for _ in range(3):
                agent.count_visit(state, action)
        agent.table.add_one(agent.table.row(state), loop, 5.0)  # the loop looks best
    option = Option(skill, agent, observation="both", min_visits=2)
    option.begin()
    taken, levels = [], GRASP.copy()
    for _ in range(4):
        action = option.act(np.concatenate([levels, levels]))
        taken.append(action)
        levels = _roll(levels, action, skill)
    assert taken[:2] == [bend, stretch]  # the loop, once
    assert taken[2] == gait  # back at the grasp levels: the gait, not the loop again


def test_bad_min_visits_are_refused_with_the_reason() -> None:
    with pytest.raises(ValueError, match="a gait has none"):
        hand_coded_option("rotate_x_pos", min_visits=3)
    measured = QLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    measured.count_visit(0, 0)
    with pytest.raises(ValueError, match="min_visits=3 needs the commanded levels"):
        Option("rotate_x_pos", measured, min_visits=3, observation="measured")
    with pytest.raises(ValueError, match="no visit counts"):
        Option("rotate_x_pos", _agent(), min_visits=3, observation="both")
    with pytest.raises(ValueError, match=">= 0"):
        Option("rotate_x_pos", _counted_agent(), min_visits=-1, observation="both")


def test_min_visits_survives_a_manifest_round_trip(tmp_path: Path) -> None:
    options = list(OptionSet.hand_coded())
    options[5] = Option("rotate_right", _counted_agent(), observation="both", min_visits=4)
    folder = OptionSet(options).save(tmp_path / "opts")
    # a dexgrip that reads only version 1 would run the option greedily: it refuses version 2
    assert json.loads((folder / "manifest.json").read_text())["format_version"] == 2
    plain = OptionSet.hand_coded().save(tmp_path / "plain")
    assert json.loads((plain / "manifest.json").read_text())["format_version"] == 1
    loaded = OptionSet.load(folder)
    assert loaded[5].min_visits == 4 and loaded[5].improvement is not None
    assert all(
        o.min_visits == 0 and o.improvement is None for o in loaded if o.skill != "rotate_right"
    )
    obs = np.concatenate([GRASP, GRASP])
    loaded[5].begin()
    options[5].begin()
    assert loaded[5].act(obs) == options[5].act(obs) == HandCodedSkill("rotate_right").act()


def test_a_sensed_option_follows_the_gait_by_its_commanded_levels() -> None:
    """The ``sensed`` view (measured, commanded, two sensor bins): the baseline reads the
    commanded levels at values 12-23, whatever the measured levels and the bins say."""
    from dexgrip.hierarchy.options import SKILL_SENSED_OBSERVATION_SPACE

    skill = "rotate_right"
    agent = QLambda(
        SKILL_SENSED_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    agent.count_visit(0, 0)  # counts, but none in the states below
    option = Option(skill, agent, observation="sensed", min_visits=3)
    option.begin()
    gait, levels, rng = HandCodedSkill(skill), GRASP.copy(), np.random.default_rng(1)
    for _ in range(10):
        measured = rng.integers(0, N_LEVELS, 12)  # stalled fingers: anything
        obs = np.concatenate([measured, levels, rng.integers(0, 4, 2)])
        action = option.act(obs)
        assert action == gait.act()
        levels = _roll(levels, action, skill)
