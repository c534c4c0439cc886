"""Learned skills are qualified in context before they are frozen (issue 6)."""

from __future__ import annotations

import numpy as np
import pytest

import dexgrip
from dexgrip.envs.actions import pair_to_action
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.hierarchy.qualify import ExploringRulePolicy, qualify_options
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.training.hierarchical import evaluate_orient


class OpenHand:
    """A 'learned' rotation that opens the hand: it drops the ball."""

    def act(self, obs: object, greedy: bool = True) -> int:
        return pair_to_action(4, 4)


def test_a_skill_that_drops_the_ball_is_replaced_by_its_gait() -> None:
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    i = dexgrip.SKILLS.index("rotate_x_pos")
    options[i] = Option("rotate_x_pos", OpenHand(), max_steps=4)
    # seed 7: starts whose rule policy uses rotate_x_pos
    chosen, report = qualify_options(OptionSet(options), episodes=2, seed=7)
    assert [r.skill for r in report] == ["rotate_x_pos"]
    assert not report[0].kept_learned and report[0].learned_drops > 0
    assert chosen[i].source == "hand_coded"


def test_rule_policy_is_a_strong_baseline() -> None:
    import gymnasium as gym

    env = gym.make("dexgrip/Orient-v0", start="mixed")
    res = evaluate_orient(env, QuadrantRulePolicy(), 6, seed=21)
    env.close()
    assert res.success.mean() >= 5 / 6 and res.drops.sum() <= 1


def test_exploring_rule_policy_only_picks_options_that_can_start() -> None:
    mask = [0, 1, 0, 0, 1, 0, 0, 0]
    always = ExploringRulePolicy(1.0, seed=0)
    picks = {always.act(12, action_mask=mask) for _ in range(50)}
    assert picks == {1, 4}
    never = ExploringRulePolicy(0.0, seed=0)
    rule = QuadrantRulePolicy()
    assert all(never.act(s, action_mask=mask) == rule.act(s) for s in range(33))


def test_exploring_rule_policy_rejects_a_bad_rate() -> None:
    with pytest.raises(ValueError, match="explore"):
        ExploringRulePolicy(1.5, seed=0)


class PausingGait:
    """A 'learned' twist that is the gait with a pause after every move: slower, as safe."""

    def __init__(self, skill: str) -> None:
        self.gait = HandCodedSkill(skill)
        self.steps = 0

    def reset(self) -> None:
        self.gait.reset()
        self.steps = 0

    def act(self, obs: object, greedy: bool = True) -> int:
        self.steps += 1
        return self.gait.act(obs) if self.steps % 2 else pair_to_action(7, 7)


def test_a_slower_skill_is_replaced_by_its_gait() -> None:
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    i = dexgrip.SKILLS.index("rotate_right")
    options[i] = Option("rotate_right", PausingGait("rotate_right"), quantum=16, max_steps=48)
    chosen, report = qualify_options(OptionSet(options), episodes=12, seed=5)
    (trial,) = report
    assert trial.learned_low_level > trial.hand_low_level
    assert not trial.kept_learned and chosen[i].source == "hand_coded"


def test_rule_policy_over_the_gaits_meets_the_headline_targets() -> None:
    """The headline's floor on 20 starts: no failure, no drop, medians near the targets (<= 60
    low-level and <= 12 high-level actions on the 1000 starts of the pipeline's evaluation;
    these 20 starts give 61.5 and 8 with today's gaits, 200 starts 58 and 7, the first gaits
    needed 95-101 low-level actions here)."""
    import gymnasium as gym

    env = gym.make("dexgrip/Orient-v0")
    res = evaluate_orient(env, QuadrantRulePolicy(), 20, seed=21)
    env.close()
    assert res.success.all() and res.drops.sum() == 0
    assert np.median(res.low_level_actions) <= 65
    assert np.median(res.high_level_actions) <= 12


def test_a_learned_option_must_do_better_not_just_as_well() -> None:
    from types import SimpleNamespace

    from dexgrip.hierarchy.qualify import does_better

    def trial(drops: list[int], success: list[int], low: list[int]) -> SimpleNamespace:
        return SimpleNamespace(
            drops=np.array(drops), success=np.array(success), low_level_actions=np.array(low)
        )

    base = trial([0, 1, 0, 0], [1, 1, 1, 0], [60, 70, 80, 90])
    assert not does_better(base, base)  # a tie (or an option never chosen) keeps the gait
    assert not does_better(trial([0, 1, 0, 0], [1, 1, 1, 0], [60, 70, 80, 95]), base)  # same
    assert does_better(trial([0, 0, 0, 0], [1, 1, 1, 0], [60, 70, 80, 90]), base)  # fewer drops
    # as many drops (both dropped the ball): no evidence, however much better the rest is
    assert not does_better(trial([0, 1, 0, 0], [1, 1, 1, 1], [50, 60, 70, 80]), base)
    safe = trial([0, 0, 0, 0], [1, 1, 1, 0], [60, 70, 80, 90])  # neither drops the ball
    assert does_better(trial([0, 0, 0, 0], [1, 1, 1, 1], [60, 70, 80, 90]), safe)  # succeeds more
    assert does_better(trial([0, 0, 0, 0], [1, 1, 1, 0], [50, 60, 80, 90]), safe)  # faster
    assert not does_better(safe, safe)
    assert not does_better(trial([0, 0, 0, 0], [1, 1, 1, 0], [70, 80, 90, 99]), base)  # slower
    assert not does_better(trial([0, 1, 1, 0], [1, 1, 1, 1], [50, 60, 70, 80]), base)  # drops
