"""Qualify learned skills in the task before they are frozen into options.

A learned skill can be good from its own training starts and still drop the ball when it runs
after another skill. Each learned option is therefore tried, one skill at a time in paper
order, in the hierarchy it will serve: the options accepted so far, hand-coded gaits for the
rest, on random starts, with :class:`~dexgrip.hierarchy.rule.ExploringRulePolicy` choosing:
the hand-coded high level, except that with probability ``explore`` a uniformly random option
that can start runs instead (high-level learning tries every option in every state it
reaches, so a skill must survive the sequences the rule never makes).

**Judged fairly** (:func:`compare`): the learned option and its gait are compared on the same
starts (trial ``k`` of both begins from the same orientation), and every drop and low-level
action is charged to the option that was running (:class:`OptionLedger`). Three measures:
drops per run of the option, tasks solved (paired: McNemar's exact test) and low-level
actions per task (paired: the sign test). The learned option is *worse* on drops when it
dropped the ball more often per run than its gait at all, and on the other two when the
one-sided test says so at level :data:`ALPHA`; *better* on any of the three when its test
says so at that level (:func:`p_more_drops`, :func:`p_greater`). It is kept when it is worse
on none and better on at least one: a tie on one measure is no loss, but an option that is
better on nothing gains nothing over the gait. An option that ran fewer than ``min_runs``
times (:data:`MIN_RUNS`) in its last trial gave no evidence: its gait stays.

**In two stages**: first on ``episodes`` starts; an option that is worse there keeps its gait
at once, one that is not is judged again on ``confirm_episodes`` starts (the first
``episodes`` of them are the same tasks), where the decision is made. Because each trial
holds the options accepted before it, interactions between learned skills are tried too. The
report gives every count and p-value.

**On grippers that are not the model** (``randomized``): each stage also runs on the same
starts with a gripper drawn per task and its sensors, once the option was not worse on
the model; it must be worse on no measure there either. Only a measure on which it is better
on the model keeps it; the report names those on which it is better there too.

**Tasks shared with the base**: a learned option's trial differs from the trial it is judged
against in that option only, so until the option first runs, a task of both is the same task;
a task in which the base never ran the gait of that skill is taken from the base, not run
again (:class:`TrialRun`). The decision is the one that running every task gives.
"""

from __future__ import annotations

import math
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.hierarchy.options import Option, OptionSet
from dexgrip.hierarchy.rule import ExploringRulePolicy
from dexgrip.training.tasks import (
    OptionLedger,
    TaskResults,
    TaskSeries,
    run_listed,
    run_series,
    task_pool,
)

__all__ = [
    "ALPHA",
    "MIN_RUNS",
    "Comparison",
    "OptionLedger",
    "Qualification",
    "Trial",
    "TrialRun",
    "binomial_tail",
    "compare",
    "p_greater",
    "p_more_drops",
    "qualify_options",
    "starts_alike",
    "trial_in_context",
]

#: Fewest runs of a learned option in its confirming trial that count as evidence.
MIN_RUNS = 30
#: One-sided level of the paired tests of success and low-level actions.
ALPHA = 0.05


# --- statistics ---------------------------------------------------------------------------
def binomial_tail(k: int, n: int, p: float) -> float:
    """``P(X >= k)`` for ``X ~ Binomial(n, p)`` (exact)."""
    if k <= 0:
        return 1.0
    if k > n:
        return 0.0
    return min(1.0, sum(math.comb(n, i) * p**i * (1.0 - p) ** (n - i) for i in range(k, n + 1)))


def p_more_drops(drops: int, runs: int, base_drops: int, base_runs: int) -> float:
    """One-sided exact p-value that an option drops the ball more often per run than the
    base: given all ``drops + base_drops`` drops, the option's share under equal rates is
    ``Binomial(total, runs / (runs + base_runs))``. The base's side of the same test (fewer
    drops) is ``p_more_drops(base_drops, base_runs, drops, runs)``."""
    total = drops + base_drops
    if total == 0 or runs + base_runs == 0:
        return 1.0
    return binomial_tail(drops, total, runs / (runs + base_runs))


def p_greater(wins: int, losses: int) -> float:
    """One-sided sign-test p-value that ``wins`` out of ``wins + losses`` untied pairs is
    more than chance (ties left out): the paired actions and McNemar's test of success."""
    return binomial_tail(wins, wins + losses, 0.5)


# --- trials -------------------------------------------------------------------------------
#: A trial's tasks and their charges (:class:`~dexgrip.training.tasks.TaskResults`).
Trial = TaskResults


class TrialRun:
    """A trial that grows: :meth:`extend` runs the tasks that :func:`trial_in_context` with
    the same arguments would run after those done so far, so a trial of 120 tasks extended to
    500 is the trial of 500, without running its first 120 again.

    Its tasks are seeded one by one (:mod:`dexgrip.training.tasks`): the tie-break generators
    of the learned policies and of the exploring rule are reseeded for each task, so runs
    that share options do not share their streams, and ``pool`` (a process pool of
    ``workers``) changes the wall time only.

    ``base``: a trial with the same seed, exploration and env whose options are these but at
    position ``differs_at``, where it holds one that can start where this one can
    (:func:`starts_alike`). Until the option at that position first runs, a task of both is
    the same task, so a task in which the base never ran its option there is taken from the
    base, not run again.
    """

    def __init__(
        self,
        options: OptionSet,
        *,
        seed: int,
        explore: float = 0.3,
        env_kwargs: dict[str, Any] | None = None,
        pool: Executor | None = None,
        workers: int = 1,
        base: TrialRun | None = None,
        differs_at: int | None = None,
    ) -> None:
        policy = ExploringRulePolicy(explore, seed)
        self.series = TaskSeries(options, policy, seed, dict(env_kwargs or {}))
        self.pool, self.workers = pool, workers
        self._done = TaskResults.joined([])
        if base is not None:
            _check_base(self.series, base.series, differs_at)
        elif differs_at is not None:
            raise ValueError(f"differs_at={differs_at!r} needs a base trial; give base=")
        self.base, self.differs_at = base, None if differs_at is None else int(differs_at)

    def __len__(self) -> int:
        return len(self._done)

    def __enter__(self) -> TrialRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def extend(self, tasks: int) -> Trial:
        """The trial's first ``tasks`` tasks, running those not run yet (and not taken from
        the base)."""
        if tasks < 0:
            raise ValueError(f"tasks must be >= 0, got {tasks}")
        if tasks > len(self):
            self._done = TaskResults.joined([self._done, self._more(tasks)])
        return self._done.head(tasks)

    def _more(self, tasks: int) -> TaskResults:
        """Tasks ``len(self)`` to ``tasks - 1``."""
        first, count = len(self), tasks - len(self)
        pool, workers = self.pool, self.workers
        if self.base is None or self.differs_at is None:  # both or neither
            return run_series(self.series, first, count, pool=pool, workers=workers)
        base = self.base.extend(tasks).take(range(first, tasks))
        ran = base.runs[:, self.differs_at] > 0
        run_here, taken = np.flatnonzero(ran), np.flatnonzero(~ran)
        own = run_listed(self.series, first + run_here, pool=pool, workers=workers)
        both = TaskResults.joined([own, base.take(taken)])
        return both.take(np.argsort(np.concatenate([run_here, taken])))

    def trial(self) -> Trial:
        """Every task run so far, with every option's charges."""
        return self._done

    def close(self) -> None:
        """Nothing to free (each chunk of tasks closes its env); for ``with`` blocks."""


def starts_alike(a: Option, b: Option) -> bool:
    """Whether two options can start in the same high-level states (held or not, target on
    top or not): the only way an option that does not run changes a task."""
    states = [(held, on_top) for held in (False, True) for on_top in (False, True)]
    return all(a.can_start(*st) == b.can_start(*st) for st in states) and a.skill == b.skill


def _check_base(series: TaskSeries, base: TaskSeries, differs_at: Any) -> None:
    """Refuse a base whose tasks are not this trial's where ``differs_at`` does not run."""
    if isinstance(differs_at, bool) or not isinstance(differs_at, int | np.integer):
        raise ValueError(f"differs_at={differs_at!r}: give the option's index 0-7 with a base")
    at = int(differs_at)
    if not 0 <= at < len(SKILLS):
        raise ValueError(f"differs_at={at}: give the option's index 0-7 with a base")
    for name, mine, theirs in (
        ("seed", series.seed, base.seed),
        ("explore", series.policy.explore, base.policy.explore),
        ("env_kwargs", dict(series.env_kwargs), dict(base.env_kwargs)),
    ):
        if mine != theirs:
            raise ValueError(f"base: its {name} {theirs!r} is not this trial's {mine!r}")
    mismatch = _options_mismatch(series.options, base.options, at)
    if mismatch is not None:
        raise ValueError(f"base: {mismatch}")


def _options_mismatch(options: OptionSet, base: OptionSet, at: int) -> str | None:
    """Why a trial over ``options`` cannot take tasks from one over ``base`` that differs at
    position ``at`` only (None: it can)."""
    for j, (a, b) in enumerate(zip(options, base, strict=True)):
        if j != at and a is not b:
            return f"its option {j} ({b.skill}) is not this trial's option"
    if not starts_alike(options[at], base[at]):
        return f"its {base[at].skill} starts in other states than this trial's"
    for opts in (options, base):
        if any(o.policy is opts[at].policy for j, o in enumerate(opts) if j != at):
            return (
                f"the policy of {opts[at].skill} is also another option's; give each option "
                "its own policy (each has its own tie-break generator)"
            )
    return None


def trial_in_context(
    options: OptionSet,
    episodes: int,
    *,
    seed: int,
    explore: float = 0.3,
    env_kwargs: dict[str, Any] | None = None,
) -> Trial:
    """``episodes`` tasks of ``dexgrip/Orient-v0`` (starts from ``seed``) over ``options``,
    chosen by :class:`ExploringRulePolicy`, with every option's charges.

    The tie-break generators of the learned policies are reseeded, so two trials with the same
    seed differ only where their options do, and the first ``n`` tasks of a longer trial are
    the tasks of a trial of ``n``.
    """
    with TrialRun(options, seed=seed, explore=explore, env_kwargs=env_kwargs) as run:
        return run.extend(episodes)


# --- judging ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Comparison:
    """A learned option against its gait on the same ``tasks`` starts.

    Runs and drops are the option's own; success and low-level actions are per task.
    ``low_level_difference``: median over tasks of (learned - gait) low-level actions.
    ``p_*``: one-sided p-values, each of its own direction (drops per run, low-level actions
    in the paired tasks, tasks solved). ``world``: ``"nominal"`` (the model) or
    ``"randomized"`` (a drawn gripper per task and its sensors).
    """

    skill: str
    tasks: int
    learned_runs: int
    learned_drops: int
    hand_runs: int
    hand_drops: int
    learned_success: float
    hand_success: float
    learned_low_level: float
    hand_low_level: float
    low_level_difference: float
    p_more_drops: float
    p_fewer_drops: float
    p_more_actions: float
    p_fewer_actions: float
    p_less_success: float
    p_more_success: float
    world: str = "nominal"

    @property
    def learned_drop_rate(self) -> float:
        return self.learned_drops / self.learned_runs if self.learned_runs else math.nan

    @property
    def hand_drop_rate(self) -> float:
        return self.hand_drops / self.hand_runs if self.hand_runs else 0.0

    @property
    def worse_on(self) -> list[str]:
        """The measures on which the learned option is worse: any higher rate of drops per run,
        or fewer tasks solved or more low-level actions at one-sided level :data:`ALPHA`."""
        worse = []
        if self.learned_drops and self.learned_drop_rate > self.hand_drop_rate:
            worse.append("drops per run")
        if self.p_less_success < ALPHA:
            worse.append("success")
        if self.p_more_actions < ALPHA:
            worse.append("low-level actions")
        return worse

    @property
    def better_on(self) -> list[str]:
        """The measures on which the learned option is better at one-sided level ALPHA."""
        tests = (
            ("drops per run", self.p_fewer_drops),
            ("success", self.p_more_success),
            ("low-level actions", self.p_fewer_actions),
        )
        return [name for name, p in tests if p < ALPHA]


def compare(learned: Trial, hand: Trial, skill: str, world: str = "nominal") -> Comparison:
    """Judge ``skill``'s learned option (``learned``) against the trial with its gait
    (``hand``) on the same starts (in ``world``)."""
    if len(learned) != len(hand):
        raise ValueError(f"trials of {len(learned)} and {len(hand)} tasks are not paired")
    k = SKILLS.index(skill)
    lo, ho = learned.episodes, hand.episodes
    diff = lo.low_level_actions - ho.low_level_actions
    slower, faster = int((diff > 0).sum()), int((diff < 0).sum())
    lost, won = int((ho.success & ~lo.success).sum()), int((lo.success & ~ho.success).sum())
    runs, drops = int(learned.runs[:, k].sum()), int(learned.drops[:, k].sum())
    base_runs, base_drops = int(hand.runs[:, k].sum()), int(hand.drops[:, k].sum())
    return Comparison(
        skill=skill,
        tasks=len(learned),
        learned_runs=runs,
        learned_drops=drops,
        hand_runs=base_runs,
        hand_drops=base_drops,
        learned_success=float(lo.success.mean()),
        hand_success=float(ho.success.mean()),
        learned_low_level=float(np.median(lo.low_level_actions)),
        hand_low_level=float(np.median(ho.low_level_actions)),
        low_level_difference=float(np.median(diff)),
        p_more_drops=p_more_drops(drops, runs, base_drops, base_runs),
        p_fewer_drops=p_more_drops(base_drops, base_runs, drops, runs),
        p_more_actions=p_greater(slower, faster),
        p_fewer_actions=p_greater(faster, slower),
        p_less_success=p_greater(lost, won),
        p_more_success=p_greater(won, lost),
        world=world,
    )


@dataclass(frozen=True)
class Qualification:
    """Outcome of one skill: kept or not, why, and its comparison at each stage."""

    skill: str
    kept_learned: bool
    reason: str
    stages: tuple[Comparison, ...]


def _where(cmp: Comparison) -> str:
    return "" if cmp.world == "nominal" else " on randomised grippers"


def _verdict(cmps: list[Comparison], final: bool, min_runs: int) -> tuple[bool, str]:
    """One stage's decision over its worlds (the nominal one first)."""
    for cmp in cmps:
        if cmp.worse_on:
            return False, f"worse on {', '.join(cmp.worse_on)} in {cmp.tasks} tasks{_where(cmp)}"
    nominal = cmps[0]
    if nominal.learned_runs == 0:
        return False, f"never ran in {nominal.tasks} tasks"
    if not final:
        return True, ""
    if nominal.learned_runs < min_runs:
        return False, f"ran {nominal.learned_runs} times in {nominal.tasks} tasks (< {min_runs})"
    if not nominal.better_on:  # better on drawn grippers alone does not keep it
        return False, f"not worse, but better on no measure in {nominal.tasks} tasks"
    better = [f"{m}{_where(c)}" for c in cmps for m in c.better_on]
    return True, f"better on {', '.join(better)}, worse on none in {nominal.tasks} tasks"


def _judge(
    skill: str,
    runs: dict[str, TrialRun],
    bases: dict[str, TrialRun],
    sizes: tuple[int, ...],
    min_runs: int,
) -> Qualification:
    """``skill``'s learned option (``runs``, one trial per world) against the base
    (``bases``), stage by stage and world by world; a longer stage begins with the tasks of
    the shorter one, the base grows as needed, and a world after one where the option was
    worse is not run."""
    stages: list[Comparison] = []
    keep, reason = False, ""
    for n in sizes:
        cmps: list[Comparison] = []
        for world, run in runs.items():
            cmps.append(compare(run.extend(n), bases[world].extend(n), skill, world))
            if cmps[-1].worse_on:
                break
        stages.extend(cmps)
        keep, reason = _verdict(cmps, n == sizes[-1], min_runs)
        if not keep:
            break
    return Qualification(skill, keep, reason, tuple(stages))


def qualify_options(
    learned: OptionSet,
    *,
    episodes: int = 120,
    confirm_episodes: int = 500,
    seed: int = 12345,
    explore: float = 0.3,
    min_runs: int = MIN_RUNS,
    env_kwargs: dict[str, Any] | None = None,
    hand_overrides: dict[str, Any] | None = None,
    workers: int = 1,
    randomized: dict[str, Any] | None = None,
) -> tuple[OptionSet, list[Qualification]]:
    """Per skill, the learned option or its gait: the learned one where it is worse on no
    measure and better on one in the task (module docstring). ``confirm_episodes`` <=
    ``episodes`` judges in one stage. ``randomized``: ``Orient-v0`` keywords (a drawn
    gripper per task, its sensors) of a second world in which every trial runs as well, on
    the same starts; the option must be worse on no measure there either (and still better
    on one on the model).

    The trials' tasks run in ``workers`` processes; the tie-break generators are reseeded
    per task on copies of the options (:mod:`dexgrip.training.tasks`), so the result does not
    depend on ``workers`` and ``learned`` is not changed.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    sizes = (episodes,) if confirm_episodes <= episodes else (episodes, confirm_episodes)
    worlds = {"nominal": dict(env_kwargs or {})}
    if randomized is not None and "randomize" not in randomized:
        raise ValueError(
            f"randomized={randomized!r} draws no gripper; give it a 'randomize' entry or None"
        )
    if randomized is not None:
        worlds["randomized"] = {**worlds["nominal"], **randomized}
    with task_pool(workers) as pool:

        def trials(
            options: list[Any], base: dict[str, TrialRun] | None = None, at: int | None = None
        ) -> dict[str, TrialRun]:
            return {
                world: TrialRun(
                    OptionSet(options),
                    seed=seed,
                    explore=explore,
                    env_kwargs=kwargs,
                    pool=pool,
                    workers=workers,
                    base=None if base is None else base[world],
                    differs_at=at,
                )
                for world, kwargs in worlds.items()
            }

        chosen = list(OptionSet.hand_coded(**(hand_overrides or {})))
        base = trials(chosen)
        report = []
        for i, skill in enumerate(SKILLS):
            if learned[i].source == "hand_coded":
                continue
            candidate = [learned[i] if j == i else o for j, o in enumerate(chosen)]
            shares = _options_mismatch(OptionSet(candidate), OptionSet(chosen), i) is None
            run = trials(candidate, base, i) if shares else trials(candidate)
            report.append(_judge(skill, run, base, sizes, min_runs))
            if report[-1].kept_learned:  # its trials become the next skill's base
                chosen, base = candidate, run
    result = OptionSet(chosen)
    result.files = {
        s: f for s, f in learned.files.items() if result[SKILLS.index(s)].source == "agent"
    }
    return result, report
