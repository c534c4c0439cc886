"""Qualify learned skills in context before freezing them into options.

A learned skill can be good from its own training starts and still drop the ball when it runs
after another skill. The learned options are therefore tried, one skill at a time in paper
order, in the hierarchy they will serve: the options accepted so far, hand-coded gaits for the
rest, on ``episodes`` random starts, with the hand-coded high-level policy
(:class:`~dexgrip.hierarchy.rule.QuadrantRulePolicy`) choosing, except that with probability
``explore`` a uniformly random option that can start is run instead. High-level learning tries
every option in every state it reaches, so a skill must also survive the sequences the rule
never makes (measured: three learned skills that passed 10 rule-only trials without a drop
then dropped the ball in 95% of the greedy high-level attempts after learning; with 30%
random options they dropped it in 12-35% of 40 trials against 2.5% for the gaits).

A learned option is kept if, with it, the ball was dropped less often (or never), the task
succeeded at least as often and needed no more low-level actions (median) than with the set
accepted so far, and it was strictly better in one of the three (:func:`does_better`);
otherwise its gait takes its place (the paper's "hand-coded initial policies"). Because each
trial includes the skills accepted before it, interactions between learned skills are tested
too (measured: skills accepted one by one against gaits only were each fine, but together
dropped the ball in half the attempts). The report says which won and why.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.hierarchy.options import OptionSet
from dexgrip.hierarchy.rule import QuadrantRulePolicy


@dataclass(frozen=True)
class Qualification:
    """Outcome of one skill's trial (rates per episode)."""

    skill: str
    kept_learned: bool
    learned_success: float
    learned_drops: float
    learned_low_level: float
    hand_success: float  # of the set accepted before this skill (gaits for this skill)
    hand_drops: float
    hand_low_level: float


class ExploringRulePolicy:
    """The rule policy, but with probability ``explore`` a random option that can start."""

    def __init__(self, explore: float, seed: int) -> None:
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"explore={explore!r} must be in [0, 1]")
        self.explore = float(explore)
        self.rule = QuadrantRulePolicy()
        self.rng = np.random.default_rng(seed)

    def act(self, obs: Any, greedy: bool = True, action_mask: Any = None) -> int:
        if self.explore and self.rng.random() < self.explore:
            allowed = np.arange(len(SKILLS))
            if action_mask is not None:
                allowed = np.flatnonzero(np.asarray(action_mask))
            return int(self.rng.choice(allowed))
        return self.rule.act(obs)


def trial_in_context(
    options: OptionSet,
    episodes: int,
    *,
    seed: int,
    explore: float = 0.3,
    env_kwargs: dict[str, Any] | None = None,
) -> Any:
    """``episodes`` high-level tasks (``dexgrip/Orient-v0`` from ``seed``) over ``options``,
    chosen by :class:`ExploringRulePolicy`; returns the ``OrientEpisodes``."""
    import gymnasium as gym

    from dexgrip.training.hierarchical import evaluate_orient

    for option in options:  # same tie-breaks in every trial: only the skill differs
        rng = getattr(option.policy, "rng", None)
        if isinstance(rng, np.random.Generator):
            option.policy.rng = np.random.default_rng(seed)
    env = gym.make("dexgrip/Orient-v0", options=options, **dict(env_kwargs or {}))
    policy = ExploringRulePolicy(explore, seed + 1)  # its own stream, not the starts'
    try:
        return evaluate_orient(env, policy, episodes, seed=seed)
    finally:
        env.close()


def does_better(trial: Any, base: Any) -> bool:
    """Whether a trial (``OrientEpisodes``) with a learned option beats the one without it:
    fewer drops (or none at all), no lower success rate, no higher median of low-level
    actions, and strictly better in at least one of the three.

    A tie is no evidence for the learned option, so its gait stays (measured: a learned twist
    that tied its gait in 120 trial tasks dropped the ball in 3 of 200 greedy evaluations
    where the gait dropped none); so does an option the trial never chose (the trial is
    unchanged). Nor is a tie on drops when both dropped the ball: a trial of a hundred tasks
    cannot tell such drop rates apart, and a drop costs more than a few actions (measured:
    the two learned twists of a default run, each with 1 drop in 120 tasks like their gaits
    and a lower median, dropped the ball in 3 of 400 rule-policy tasks; the gaits in none)."""
    drops, base_drops = trial.drops.sum(), base.drops.sum()
    success, base_success = trial.success.mean(), base.success.mean()
    low = np.median(trial.low_level_actions)
    base_low = np.median(base.low_level_actions)
    safer = drops < base_drops or drops == 0
    no_worse = safer and success >= base_success and low <= base_low
    return bool(no_worse and (drops < base_drops or success > base_success or low < base_low))


def qualify_options(
    learned: OptionSet,
    *,
    episodes: int = 120,
    seed: int = 12345,
    explore: float = 0.3,
    env_kwargs: dict[str, Any] | None = None,
    hand_overrides: dict[str, Any] | None = None,
) -> tuple[OptionSet, list[Qualification]]:
    """Per skill, the learned option or the hand-coded one, whichever does better in context.

    The learned policies' tie-break generators are reseeded for each trial (they only break
    ties between equal Q values); callers that need them afterwards should save them first.
    """
    kwargs = dict(env_kwargs or {})
    hand = OptionSet.hand_coded(**(hand_overrides or {}))
    chosen = list(hand)
    base = trial_in_context(
        OptionSet(chosen), episodes, seed=seed, explore=explore, env_kwargs=kwargs
    )
    report = []
    for i, skill in enumerate(SKILLS):
        option = learned[i]
        if option.source == "hand_coded":
            continue
        candidate = [option if j == i else o for j, o in enumerate(chosen)]
        res = trial_in_context(
            OptionSet(candidate), episodes, seed=seed, explore=explore, env_kwargs=kwargs
        )
        keep = does_better(res, base)
        report.append(
            Qualification(
                skill,
                keep,
                float(res.success.mean()),
                float(res.drops.mean()),
                float(np.median(res.low_level_actions)),
                float(base.success.mean()),
                float(base.drops.mean()),
                float(np.median(base.low_level_actions)),
            )
        )
        if keep:
            chosen, base = candidate, res
    result = OptionSet(chosen)
    result.files = {
        s: f for s, f in learned.files.items() if result[SKILLS.index(s)].source == "agent"
    }
    return result, report
