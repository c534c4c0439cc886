"""Learned skills are qualified in the task, against their gaits, before they are frozen."""

from __future__ import annotations

import numpy as np
import pytest

import dexgrip
from dexgrip.envs.actions import pair_to_action
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.hierarchy.rule import ExploringRulePolicy, QuadrantRulePolicy
from dexgrip.training.hierarchical import OrientEpisodes, evaluate_orient
from dexgrip.training.qualify import (
    Trial,
    TrialRun,
    binomial_tail,
    compare,
    p_greater,
    p_more_drops,
    qualify_options,
    trial_in_context,
)


class OpenHand:
    """A 'learned' rotation that opens the hand: it drops the ball."""

    def act(self, obs: object, greedy: bool = True) -> int:
        return pair_to_action(4, 4)


def test_a_skill_that_drops_the_ball_is_replaced_by_its_gait() -> None:
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    i = dexgrip.SKILLS.index("rotate_x_pos")
    options[i] = Option("rotate_x_pos", OpenHand(), max_steps=4)
    # seed 7: starts whose rule policy uses rotate_x_pos
    chosen, report = qualify_options(OptionSet(options), episodes=2, confirm_episodes=6, seed=7)
    assert [r.skill for r in report] == ["rotate_x_pos"]
    (stage,) = report[0].stages  # rejected in the first stage: no confirming trial
    assert not report[0].kept_learned and "drops per run" in report[0].reason
    assert stage.learned_drops > 0 and stage.learned_drops <= stage.learned_runs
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


class WaitingGait:
    """A 'learned' skill that holds still for 12 actions (two cycles of a 6-action gait) before
    it plays the gait: slower, as safe."""

    def __init__(self, skill: str) -> None:
        self.gait = HandCodedSkill(skill)
        self.wait = 12
        self.steps = 0

    def reset(self) -> None:
        self.gait.reset()
        self.steps = 0

    def act(self, obs: object, greedy: bool = True) -> int:
        self.steps += 1
        return pair_to_action(7, 7) if self.steps <= self.wait else self.gait.act(obs)


def test_a_slower_skill_is_replaced_by_its_gait() -> None:
    """A lift that waits 12 actions first: every task runs it, so the paired tasks show it."""
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    i = dexgrip.SKILLS.index("lift")
    options[i] = Option("lift", WaitingGait("lift"), min_steps=20, max_steps=40)
    chosen, report = qualify_options(OptionSet(options), episodes=16, confirm_episodes=0, seed=5)
    ((stage,),) = [r.stages for r in report]
    assert stage.low_level_difference > 0 and stage.learned_low_level > stage.hand_low_level
    assert stage.better_on == [] and not report[0].kept_learned
    assert chosen[i].source == "hand_coded"


def test_a_learned_option_that_ties_its_gait_everywhere_keeps_the_gait() -> None:
    """The gait itself, saved as a learned option: worse on nothing, better on nothing."""
    import dataclasses

    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    i = dexgrip.SKILLS.index("rotate_right")
    options[i] = dataclasses.replace(options[i], source="agent")
    chosen, report = qualify_options(
        OptionSet(options), episodes=3, confirm_episodes=5, seed=6, min_runs=1
    )
    (result,) = report
    first, confirmed = result.stages  # not worse in the first stage: judged again
    assert (first.tasks, confirmed.tasks) == (3, 5)
    assert confirmed.learned_runs == confirmed.hand_runs > 0  # the same tasks, run alike
    assert confirmed.learned_drops == confirmed.hand_drops
    assert confirmed.low_level_difference == 0 and confirmed.p_more_actions == 1.0
    assert confirmed.worse_on == [] and confirmed.better_on == []
    assert not result.kept_learned and "better on no measure" in result.reason
    assert chosen[i].source == "hand_coded"
    # too few runs are no evidence either way
    _, report = qualify_options(OptionSet(options), episodes=3, confirm_episodes=5, seed=6)
    assert not report[0].kept_learned and "(< 30)" in report[0].reason


def test_an_option_better_on_one_measure_and_worse_on_none_is_kept(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The decision flow on made-up trials: faster in every task and as safe -> kept, and it
    becomes the base of the next skill's trial."""
    import dataclasses

    import dexgrip.training.qualify as qualify

    k = dexgrip.SKILLS.index("rotate_left")
    calls: list[tuple[int, bool]] = []

    class FakeRun:
        def __init__(self, options: OptionSet, **kwargs: object) -> None:
            self.learned = options[k].source == "agent"
            self.done = 0

        def extend(self, tasks: int) -> Trial:
            if tasks > self.done:  # only the tasks not run yet are run
                calls.append((tasks - self.done, self.learned))
                self.done = tasks
            low = [60 - 5 * self.learned] * tasks
            return _trial([0] * tasks, [1] * tasks, low, runs=1, k=k)

        def close(self) -> None:
            pass

    monkeypatch.setattr(qualify, "TrialRun", FakeRun)
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    options[k] = dataclasses.replace(options[k], source="agent")
    chosen, report = qualify_options(OptionSet(options), episodes=6, confirm_episodes=40)
    (result,) = report
    assert result.kept_learned and result.reason.startswith("better on low-level actions")
    assert [s.tasks for s in result.stages] == [6, 40]
    # each side runs its first 6 tasks once, then only the 34 that confirm
    assert calls == [(6, True), (6, False), (34, True), (34, False)]
    assert chosen[k].source == "agent"


def test_an_option_worse_on_randomised_grippers_keeps_its_gait(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Faster than its gait on the model in every task, but it drops the ball on drawn
    grippers where its gait does not: the randomised world, run on the same starts once the
    model's was passed, decides."""
    import dataclasses

    import dexgrip.training.qualify as qualify

    k = dexgrip.SKILLS.index("lift")
    calls: list[tuple[str, bool, int]] = []

    class FakeRun:
        def __init__(self, options: OptionSet, **kwargs: object) -> None:
            self.learned = options[k].source == "agent"
            world = kwargs["env_kwargs"]
            self.world = "randomized" if "randomize" in world else "nominal"  # type: ignore[operator]

        def extend(self, tasks: int) -> Trial:
            calls.append((self.world, self.learned, tasks))
            dropped = self.learned and self.world == "randomized"
            drops = [int(dropped)] + [0] * (tasks - 1)
            return _trial(drops, [1] * tasks, [60 - 5 * self.learned] * tasks, runs=1, k=k)

    monkeypatch.setattr(qualify, "TrialRun", FakeRun)
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    options[k] = dataclasses.replace(options[k], source="agent")
    world = {"randomize": True, "sensors": "realistic"}
    chosen, (result,) = qualify_options(
        OptionSet(options), episodes=6, confirm_episodes=40, randomized=world
    )
    assert not result.kept_learned and chosen[k].source == "hand_coded"
    assert result.reason == "worse on drops per run in 6 tasks on randomised grippers"
    assert [(c.world, c.tasks) for c in result.stages] == [("nominal", 6), ("randomized", 6)]
    assert result.stages[0].better_on == ["low-level actions"]
    # judged on the model alone it is kept, and no randomised trial runs
    calls.clear()
    chosen, (alone,) = qualify_options(OptionSet(options), episodes=6, confirm_episodes=40)
    assert alone.kept_learned and chosen[k].source == "agent"
    assert {world for world, *_ in calls} == {"nominal"}


def test_better_on_drawn_grippers_alone_keeps_the_gait(monkeypatch: pytest.MonkeyPatch) -> None:
    """A tie on the model and faster on drawn grippers: the randomised world can only take an
    option away, so the gait stays; a world that draws no gripper is refused."""
    import dataclasses

    import dexgrip.training.qualify as qualify

    k = dexgrip.SKILLS.index("lift")

    class FakeRun:
        def __init__(self, options: OptionSet, **kwargs: object) -> None:
            faster = options[k].source == "agent" and "randomize" in kwargs["env_kwargs"]  # type: ignore[operator]
            self.low = 55 if faster else 60

        def extend(self, tasks: int) -> Trial:
            return _trial([0] * tasks, [1] * tasks, [self.low] * tasks, runs=1, k=k)

    monkeypatch.setattr(qualify, "TrialRun", FakeRun)
    options = [hand_coded_option(s) for s in dexgrip.SKILLS]
    options[k] = dataclasses.replace(options[k], source="agent")
    world = {"randomize": True}
    _, (result,) = qualify_options(
        OptionSet(options), episodes=6, confirm_episodes=40, randomized=world
    )
    assert result.stages[-1].world == "randomized" and result.stages[-1].better_on
    assert not result.kept_learned and "better on no measure in 40 tasks" in result.reason
    with pytest.raises(ValueError, match="draws no gripper"):
        qualify_options(OptionSet(options), episodes=6, randomized={"sensors": "realistic"})


def test_runs_that_share_a_learned_policy_keep_their_own_tie_break_streams() -> None:
    """An untrained twist breaks every tie with its generator: two runs over the same agent,
    extended in turn, are each the trial run alone."""
    from dexgrip.agents import SarsaLambda
    from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, SKILL_OBSERVATION_SPACE

    agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    options = list(OptionSet.hand_coded())
    k = dexgrip.SKILLS.index("rotate_right")
    options[k] = Option("rotate_right", agent, max_steps=4)
    shared = OptionSet(options)
    alone = trial_in_context(shared, 4, seed=5)
    assert alone.runs[:, k].sum() > 0  # the twist ran, so its ties drew numbers
    with TrialRun(shared, seed=5) as a, TrialRun(shared, seed=5) as b:
        a.extend(2)
        b.extend(3)
        first, second = a.extend(4), b.extend(4)
    for trial in (first, second):
        assert trial.episodes.rows() == alone.episodes.rows()
        assert np.array_equal(trial.actions, alone.actions)


def _untrained_twist() -> tuple[OptionSet, OptionSet, int]:
    """The gaits, and the gaits with an untrained agent as ``rotate_right`` (starting where
    the gait starts); its index."""
    import dataclasses

    from dexgrip.agents import SarsaLambda
    from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, SKILL_OBSERVATION_SPACE

    agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    gaits = OptionSet.hand_coded()
    k = dexgrip.SKILLS.index("rotate_right")
    options = list(gaits)
    options[k] = dataclasses.replace(gaits[k], policy=agent, source="agent")
    return gaits, OptionSet(options), k


@pytest.mark.parametrize("world", [{}, {"randomize": True, "sensors": "realistic"}])
def test_a_trial_over_a_base_takes_from_it_the_tasks_its_option_never_ran_in(
    world: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dexgrip.training.qualify as qualify

    gaits, candidate, k = _untrained_twist()
    alone = trial_in_context(candidate, 8, seed=5, env_kwargs=world)
    ran: list[int] = []
    real = qualify.run_listed

    def listed(series: object, tasks: list[int], **kwargs: object) -> Trial:
        ran.extend(int(t) for t in tasks)
        return real(series, tasks, **kwargs)

    base = TrialRun(gaits, seed=5, env_kwargs=world)
    shared = TrialRun(candidate, seed=5, env_kwargs=world, base=base, differs_at=k)
    monkeypatch.setattr(qualify, "run_listed", listed, raising=True)
    shared.extend(3)
    trial = shared.extend(8)
    used = base.trial().runs[:, k] > 0
    assert ran == list(np.flatnonzero(used)) and 0 < len(ran) < 8  # only where the twist ran
    assert trial.episodes.rows() == alone.episodes.rows()
    assert trial.physics == alone.physics
    for name in ("runs", "drops", "actions"):
        assert np.array_equal(getattr(trial, name), getattr(alone, name))


def test_a_base_must_differ_at_one_option_that_starts_alike() -> None:
    import dataclasses

    gaits, candidate, k = _untrained_twist()
    base = TrialRun(gaits, seed=5)
    with pytest.raises(ValueError, match="differs_at"):
        TrialRun(candidate, seed=5, base=base)
    with pytest.raises(ValueError, match="base"):
        TrialRun(candidate, seed=6, base=base, differs_at=k)
    with pytest.raises(ValueError, match="base"):
        TrialRun(candidate, seed=5, base=base, differs_at=k - 1)
    anywhere = list(candidate)
    anywhere[k] = dataclasses.replace(candidate[k], initiation="held")
    with pytest.raises(ValueError, match="other states"):
        TrialRun(OptionSet(anywhere), seed=5, base=base, differs_at=k)
    with pytest.raises(ValueError, match="needs a base"):
        TrialRun(candidate, seed=5, differs_at=k)
    with pytest.raises(ValueError, match="differs_at=True"):
        TrialRun(candidate, seed=5, base=base, differs_at=True)
    twice = list(candidate)  # the learned policy at two positions: one tie-break stream
    twice[k + 1] = dataclasses.replace(twice[k + 1], policy=candidate[k].policy)
    other_base = list(gaits)
    other_base[k + 1] = twice[k + 1]
    with pytest.raises(ValueError, match="its own policy"):
        TrialRun(
            OptionSet(twice), seed=5, base=TrialRun(OptionSet(other_base), seed=5), differs_at=k
        )


def test_qualification_runs_every_task_of_options_that_share_a_policy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import dataclasses

    import dexgrip.training.qualify as qualify

    _, candidate, k = _untrained_twist()
    twice = list(candidate)  # the same untrained agent as both twists
    twice[k + 1] = dataclasses.replace(twice[k + 1], policy=candidate[k].policy, source="agent")
    # every option kept: rotate_left is then tried beside the kept rotate_right's agent
    monkeypatch.setattr(qualify, "_verdict", lambda *args: (True, "kept"))
    chosen, report = qualify_options(OptionSet(twice), episodes=2, confirm_episodes=0, seed=5)
    assert [r.skill for r in report] == ["rotate_right", "rotate_left"]
    assert chosen[k].policy is chosen[k + 1].policy
    assert all(r.stages[0].tasks == 2 for r in report)


def test_a_chain_of_bases_gives_the_trials_run_alone() -> None:
    """A kept option's trial becomes the next one's base (as in qualify_options)."""
    import dataclasses

    gaits, candidate, k = _untrained_twist()
    low = dexgrip.SKILLS.index("lower")
    kept = list(gaits)
    kept[low] = dataclasses.replace(gaits[low], source="agent")
    first = TrialRun(OptionSet(kept), seed=5, base=TrialRun(gaits, seed=5), differs_at=low)
    first.extend(6)
    both = list(kept)
    both[k] = candidate[k]
    second = TrialRun(OptionSet(both), seed=5, base=first, differs_at=k)
    alone = trial_in_context(OptionSet(both), 6, seed=5)
    assert second.extend(6).episodes.rows() == alone.episodes.rows()
    assert np.array_equal(second.trial().actions, alone.actions)


def test_an_extended_trial_is_the_longer_trial() -> None:
    options = OptionSet.hand_coded()
    run = TrialRun(options, seed=3)
    try:
        short = run.extend(2)
        extended = run.extend(4)
        assert run.extend(3).episodes.rows() == extended.head(3).episodes.rows()  # no new task
    finally:
        run.close()
    long = trial_in_context(options, 4, seed=3)
    with pytest.raises(ValueError, match="tasks must be >= 0"):
        trial_in_context(options, -1, seed=3)
    assert extended.episodes.rows() == long.episodes.rows()
    assert short.episodes.rows() == long.head(2).episodes.rows()
    for name in ("runs", "drops", "actions"):
        assert np.array_equal(getattr(extended, name), getattr(long, name))


def test_a_longer_trial_begins_with_the_tasks_of_a_shorter_one() -> None:
    options = OptionSet.hand_coded()
    short = trial_in_context(options, 2, seed=3)
    long = trial_in_context(options, 4, seed=3).head(2)
    assert short.episodes.rows() == long.episodes.rows()
    for name in ("runs", "drops", "actions"):
        assert np.array_equal(getattr(short, name), getattr(long, name))
    # every low-level action of a task is charged to some option
    assert np.array_equal(short.actions.sum(axis=1), short.episodes.low_level_actions)
    assert short.runs[:, dexgrip.SKILLS.index("lift")].min() >= 1


def test_rule_policy_over_the_gaits_meets_the_headline_targets() -> None:
    """The headline's floor on 100 starts: no failure, no drop, medians within the targets
    (<= 60 low-level and <= 12 high-level actions on the 1000 starts of the pipeline's
    evaluation). These 100 starts give 55 and 7 with today's gaits, 63.5 and 8 when the tilts
    stopped only at the end of a cycle; the first gaits needed 95-101 here."""
    import gymnasium as gym

    env = gym.make("dexgrip/Orient-v0")
    res = evaluate_orient(env, QuadrantRulePolicy(), 100, seed=21)
    env.close()
    assert res.success.all() and res.drops.sum() == 0
    assert np.median(res.low_level_actions) <= 60
    assert np.median(res.high_level_actions) <= 12


def test_binomial_tail_and_the_one_sided_tests_match_hand_computed_values() -> None:
    assert binomial_tail(2, 3, 0.5) == pytest.approx(0.5)  # (3 + 1) / 8
    assert binomial_tail(1, 2, 0.1) == pytest.approx(0.19)  # 1 - 0.9^2
    assert binomial_tail(0, 5, 0.3) == 1.0 and binomial_tail(4, 3, 0.5) == 0.0
    assert p_greater(5, 0) == pytest.approx(1 / 32)
    assert p_greater(0, 0) == 1.0
    assert p_more_drops(3, 100, 0, 100) == pytest.approx(1 / 8)
    # the same rate per run: 2 in 200 against 1 in 100; share 2/3 of 3 drops
    assert p_more_drops(2, 200, 1, 100) == pytest.approx(20 / 27)
    assert p_more_drops(0, 50, 0, 80) == 1.0


def _trial(drops: list[int], success: list[int], low: list[int], runs: int, k: int) -> Trial:
    """A hand-made trial: skill ``k`` runs ``runs`` times per task and owns every drop."""
    n = len(drops)
    rows = [[1, low[t], drops[t], bool(success[t]), 0.0, 0, None] for t in range(n)]
    charges = np.zeros((n, len(dexgrip.SKILLS)), dtype=np.int64)
    per_run = charges.copy()
    per_run[:, k] = runs
    owned = charges.copy()
    owned[:, k] = drops
    return Trial(OrientEpisodes.from_rows(rows), per_run, owned, charges)


def test_compare_charges_drops_per_run_and_pairs_the_tasks() -> None:
    k = dexgrip.SKILLS.index("rotate_left")
    low = [60, 70, 80, 90, 65, 75]
    base = _trial([0, 1, 0, 0, 0, 0], [1, 1, 1, 0, 1, 1], low, runs=2, k=k)
    same = compare(base, base, "rotate_left")
    assert same.worse_on == [] and same.better_on == [] and same.low_level_difference == 0
    assert (same.learned_runs, same.learned_drops) == (12, 1)
    # twice the runs with the same drop: a lower rate per run (not significantly: not better)
    busier = _trial([0, 1, 0, 0, 0, 0], [1, 1, 1, 0, 1, 1], low, runs=4, k=k)
    assert compare(busier, base, "rotate_left").worse_on == []
    assert compare(base, busier, "rotate_left").worse_on == ["drops per run"]
    # one slower task is noise; slower in all six is not (sign test p = 1/64)
    one = _trial([0, 1, 0, 0, 0, 0], [1, 1, 1, 0, 1, 1], [70, *low[1:]], runs=2, k=k)
    assert compare(one, base, "rotate_left").worse_on == []
    slower = _trial([0, 1, 0, 0, 0, 0], [1, 1, 1, 0, 1, 1], [x + 5 for x in low], runs=2, k=k)
    cmp = compare(slower, base, "rotate_left")
    assert cmp.worse_on == ["low-level actions"] and cmp.p_more_actions == pytest.approx(1 / 64)
    assert cmp.low_level_difference == 5
    cmp = compare(base, slower, "rotate_left")  # the other way round: faster everywhere
    assert cmp.better_on == ["low-level actions"] and cmp.worse_on == []
    # one task lost is noise (McNemar p = 0.5); five lost of five is not
    fails = _trial([0, 1, 0, 0, 0, 0], [1, 0, 1, 0, 1, 1], low, runs=2, k=k)
    assert compare(fails, base, "rotate_left").p_less_success == pytest.approx(0.5)
    assert compare(fails, base, "rotate_left").worse_on == []
    none = _trial([0, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], low, runs=2, k=k)
    assert compare(none, base, "rotate_left").worse_on == ["success"]
    with pytest.raises(ValueError, match="not paired"):
        compare(base.head(2), base, "rotate_left")
