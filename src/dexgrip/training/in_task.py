"""Learning an option where it runs: inside the orientation task, on the task's cost.

The skill objective (reward (1) with its shaping, :mod:`dexgrip.training.skill_training_env`)
pays for rotation. The task pays for low-level actions. :func:`run_in_task` lets a skill
agent play the option it will be frozen into (:func:`~dexgrip.hierarchy.options.learned_defaults`
and the config's observation) inside ``dexgrip/Orient-v0``, with the hand-coded gaits as the
other options and :class:`~dexgrip.hierarchy.rule.ExploringRulePolicy` choosing. Each run of
the option is one episode of the agent:

- it starts where the high level chooses the option, after the lift and the options before;
- it ends where the option's termination rule ends it in the task (then the option's
  settling pauses and homing steps, which are charged to it);
- it pays -1 per low-level step, and at its end minus the task's cost to go from the state it
  hands over (:class:`CostToGo`): the remaining low-level actions of the gaits' hierarchy from
  there under the rule policy, measured (:func:`measure_cost_to_go`). A run that drops the
  ball, or loses it from the hand, costs a failed task (:attr:`CostToGo.failed_cost`): on the
  gripper a falling ball may miss the seat, and the task's targets count drops apart.

The sum of an episode's rewards is minus the option's low-level steps and the cost to go of
its end: the task's actions from the hand-over, which the option controls. Demonstrations are
the gait played as this option in the same tasks (:func:`gait_in_task`), replayed backwards.
``dexgrip.training.skill_trainer`` trains so for ``objective = "task"``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip.agents import TabularAgent
from dexgrip.constants import SKILLS
from dexgrip.envs.observations import agent_observation_space
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.hierarchy.observation import HEIGHT_STATES, N_STATES
from dexgrip.hierarchy.options import (
    SKILL_OBSERVATION_SPACE,
    SettingsOnlyPolicy,
    learned_defaults,
)
from dexgrip.hierarchy.rule import ExploringRulePolicy, QuadrantRulePolicy
from dexgrip.training.demonstrations import Transition, replay_backwards
from dexgrip.training.loop import EpisodeStats
from dexgrip.training.skill_config import COST_TASKS, IN_TASK_SKILLS
from dexgrip.training.skill_training_env import TASK_EXPLORE

__all__ = [
    "COST_SEED_OFFSET",
    "COST_TASKS",
    "IN_TASK_SKILLS",
    "CostToGo",
    "OptionLearner",
    "fill_unvisited",
    "gait_in_task",
    "measure_cost_to_go",
    "run_in_task",
    "task_option_kwargs",
    "task_option_settings",
    "task_option_space",
]

#: The cost to go's seed is the training seed plus this (apart from the training tasks').
COST_SEED_OFFSET = 15485863


@dataclass(frozen=True)
class CostToGo:
    """The task's remaining low-level actions from each high-level state.

    Attributes:
        costs: per high-level state (``Discrete(33)`` index), the mean remaining low-level
            actions of the tasks that passed it between two options, plus ``failed_cost``
            for a task that ended unsolved; a state no task passed gets the largest cost of
            the states with its height.
        visits: per state, how many option boundaries measured it.
        failed_cost: the cost of a failed task: the time limit's high-level actions times
            the mean low-level steps per high-level action.
    """

    costs: np.ndarray
    visits: np.ndarray
    failed_cost: float

    def after(self, state: int, *, success: bool, lost: bool, dropped: bool = False) -> float:
        """The cost to go after an option that handed over ``state`` (``dropped``: the ball
        fell in the option's run; ``lost``: it left the hand and ended the task)."""
        if dropped or lost:
            return self.failed_cost
        if success:
            return 0.0
        return float(self.costs[int(state)])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "costs": [round(float(c), 3) for c in self.costs],
            "visits": [int(v) for v in self.visits],
            "failed_cost": self.failed_cost,
        }


def fill_unvisited(sums: np.ndarray, visits: np.ndarray) -> np.ndarray:
    """Mean cost per state; unvisited states get the largest mean of their height's states."""
    costs = np.divide(sums, visits, out=np.zeros_like(sums), where=visits > 0)
    per_height = costs.reshape(len(HEIGHT_STATES), -1)
    seen = visits.reshape(len(HEIGHT_STATES), -1) > 0
    for h in range(per_height.shape[0]):
        fill = per_height[h][seen[h]].max() if seen[h].any() else costs[visits > 0].max()
        per_height[h][~seen[h]] = fill
    return per_height.reshape(-1)


def measure_cost_to_go(tasks: int = COST_TASKS, *, seed: int) -> CostToGo:
    """:class:`CostToGo` of the gaits' hierarchy under the rule policy, from ``tasks`` tasks
    of ``dexgrip/Orient-v0`` (``start="mixed"``: half from the seat, half held), the first
    seeded with ``seed``."""
    if tasks < 1:
        raise ValueError(f"tasks must be >= 1, got {tasks}")
    env = gym.make("dexgrip/Orient-v0", options=OptionSet.hand_coded(), start="mixed")
    assert env.spec is not None and env.spec.max_episode_steps is not None  # registered
    limit = env.spec.max_episode_steps
    rule = QuadrantRulePolicy()
    passed: list[tuple[int, int, bool]] = []  # (state, remaining low-level steps, solved)
    options, option_steps = 0, 0
    try:
        for i in range(tasks):
            obs, info = env.reset(seed=seed if i == 0 else None)
            boundaries: list[tuple[int, int]] = []  # (state, low-level steps so far)
            while True:
                boundaries.append((int(obs), int(info["low_level_steps"])))
                obs, _, term, trunc, info = env.step(rule.act(obs))
                options, option_steps = options + 1, option_steps + int(info["duration"])
                if term or trunc:
                    break
            total, solved = int(info["low_level_steps"]), bool(info["success"])
            passed.extend((state, total - steps, solved) for state, steps in boundaries)
    finally:
        env.close()
    failed = float(limit * option_steps / max(options, 1))
    sums, visits = np.zeros(N_STATES), np.zeros(N_STATES)
    for state, remaining, solved in passed:
        sums[state] += remaining + (0.0 if solved else failed)
        visits[state] += 1
    return CostToGo(fill_unvisited(sums, visits), visits.astype(np.int64), failed)


def task_option_kwargs(skill: str, observation: str) -> dict[str, Any]:
    """The settings of the option that ``skill`` learns as: ``learned_defaults`` and its
    ``observation`` mode."""
    return {**learned_defaults(skill), "observation": observation}


def task_option_settings(skill: str, observation: str) -> dict[str, Any]:
    """:meth:`Option.settings` of that option."""
    return Option(skill, SettingsOnlyPolicy(), **task_option_kwargs(skill, observation)).settings()


def task_option_space(observation: str) -> gym.Space:
    """The observation space of a skill agent that learns as an option seeing ``observation``."""
    return agent_observation_space(SKILL_OBSERVATION_SPACE, observation)


class OptionLearner:
    """The policy of the option that learns in the task: each run of the option is one of the
    agent's episodes (module docstring).

    ``act`` is called by the option at each of its policy's actions; :meth:`finish` after the
    option's high-level step, with its low-level steps and the cost to go of its end. With a
    ``gait`` the gait acts instead of the agent and the runs are kept as demonstrations
    (:attr:`demonstrations`) instead of learned from.
    """

    def __init__(self, agent: TabularAgent, gait: HandCodedSkill | None = None) -> None:
        self.agent = agent
        self.gait = gait
        self.demonstrations: list[list[Transition]] = []
        self._path: list[Transition] = []
        self._running = False
        self._acted = 0
        self._last: tuple[int, int] | None = None  # the last (state, action) of a demo run
        self._last_obs: Any = None

    @property
    def running(self) -> bool:
        """Whether the option acted since the last :meth:`finish`."""
        return self._running

    def reset(self) -> None:
        """A run of the option begins (``Option.begin``)."""
        self._running, self._acted, self._path, self._last = False, 0, [], None
        if self.gait is not None:
            self.gait.reset()

    def act(self, obs: Any, greedy: bool = True) -> int:
        """The run's next action at ``obs``; learns -1 for the step before."""
        if self.gait is not None:
            action = self.gait.act(obs)
            state = self.agent.indexer(obs)
            if self._last is not None:
                self._path.append((*self._last, -1.0, state, False))
            self._last = (state, action)
        elif not self._running:
            action = self.agent.start(obs)
        else:
            step = self.agent.step(-1.0, obs, False, False)
            assert step is not None  # not a terminal step
            action = step
        self._running, self._acted, self._last_obs = True, self._acted + 1, obs
        return int(action)

    def finish(self, duration: int, cost_to_go: float) -> EpisodeStats:
        """End the run: its last step pays -1, the ``duration - actions`` low-level steps that
        were not the policy's (settling pauses, homing), and ``cost_to_go``. Returns the run's
        stats (return, policy actions)."""
        final = -1.0 - (duration - self._acted) - cost_to_go
        if self.gait is not None:
            assert self._last is not None
            self._path.append((*self._last, final, self._last[0], True))
            self.demonstrations.append(self._path)
        else:
            self.agent.step(final, self._last_obs, True, False)
        stats = EpisodeStats(0, -(duration + cost_to_go), self._acted, True)
        self._running = False
        return stats


def _options(skill: str, learner: OptionLearner, option_kwargs: dict[str, Any]) -> OptionSet:
    """The gaits, with ``skill``'s option played by ``learner``."""
    return OptionSet(
        [
            Option(s, learner, **option_kwargs) if s == skill else hand_coded_option(s)
            for s in SKILLS
        ]
    )


def run_in_task(
    skill: str,
    learner: OptionLearner,
    cost: CostToGo,
    *,
    runs: int,
    max_actions: int | None,
    seed: int,
    option_kwargs: dict[str, Any] | None = None,
    callback: Callable[[EpisodeStats], bool | None] | None = None,
) -> list[EpisodeStats]:
    """Tasks of ``dexgrip/Orient-v0`` (the first seeded with ``seed``) in which ``learner``
    plays ``skill``'s option, until ``runs`` runs of it or ``max_actions`` of its actions
    (whichever comes first; the run that reaches it is finished) or ``callback`` returns
    False. ``option_kwargs``: the option's settings (default ``learned_defaults``)."""
    if skill not in IN_TASK_SKILLS:
        raise ValueError(
            f"skill {skill!r} cannot learn in the task; choose one of {IN_TASK_SKILLS}"
        )
    kwargs = learned_defaults(skill) if option_kwargs is None else dict(option_kwargs)
    env = gym.make("dexgrip/Orient-v0", options=_options(skill, learner, kwargs))
    policy = ExploringRulePolicy(TASK_EXPLORE, seed + 1)  # as in task starts and qualification
    stats: list[EpisodeStats] = []
    actions, first = 0, True
    try:
        while len(stats) < runs and (max_actions is None or actions < max_actions):
            obs, info = env.reset(seed=seed if first else None)
            first = False
            done = False
            while not done:
                obs, _, term, trunc, info = env.step(
                    policy.act(obs, action_mask=info["action_mask"])
                )
                done = bool(term or trunc)
                if not learner.running:
                    continue
                lost = bool(term) and not info["success"]  # a time limit is not the option's
                end = cost.after(
                    int(obs), success=info["success"], lost=lost, dropped=info["dropped"]
                )
                run = learner.finish(info["duration"], end)
                run = EpisodeStats(len(stats), run.return_, run.length, True)
                stats.append(run)
                actions += run.length
                stop = callback is not None and callback(run) is False
                if (
                    stop
                    or len(stats) >= runs
                    or (max_actions is not None and actions >= max_actions)
                ):
                    return stats
    finally:
        env.close()
    return stats


def gait_in_task(
    skill: str,
    agent: TabularAgent,
    cost: CostToGo,
    runs: int,
    *,
    sweeps: int,
    alpha: float,
    seed: int,
    option_kwargs: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Seed ``agent`` with ``runs`` runs of ``skill``'s gait played as the learning option in
    the task, replayed ``sweeps`` times backwards (:func:`replay_backwards`)."""
    learner = OptionLearner(agent, gait=HandCodedSkill(skill))
    played = run_in_task(
        skill,
        learner,
        cost,
        runs=runs,
        max_actions=None,
        seed=seed,
        option_kwargs=option_kwargs,
    )
    replay_backwards(agent, learner.demonstrations, sweeps=sweeps, alpha=alpha)
    return {
        "transitions": float(sum(len(r) for r in learner.demonstrations)),
        "states": float(agent.table.n_rows),
        "mean_return": float(np.mean([r.return_ for r in played])) if played else 0.0,
    }
