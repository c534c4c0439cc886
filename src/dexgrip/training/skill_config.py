"""What decides one skill's training run: :class:`SkillTrainingConfig` and its tuned
defaults (:func:`default_config`). ``docs/skill_learning.md`` explains the choices."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from dexgrip.agents import QLambda, QLearning, Sarsa, SarsaLambda, TabularAgent
from dexgrip.agents.schedules import (
    ExponentialDecay,
    Schedule,
    as_schedule,
    schedule_from_dict,
)
from dexgrip.agents.tabular import TRACE_KINDS
from dexgrip.constants import SKILLS
from dexgrip.envs.observations import OPTION_VIEWS, check_view
from dexgrip.envs.skills import skill_spec
from dexgrip.envs.starts import CHAIN_STEPS, MAX_CONTINUES, TASK_OPTIONS
from dexgrip.registration import SKILL_TRAINING_MAX_EPISODE_STEPS

__all__ = [
    "ALGORITHMS",
    "COST_TASKS",
    "DEFAULT_MAX_ACTIONS",
    "IN_TASK_SKILLS",
    "LAMBDA_ALGORITHMS",
    "OBJECTIVES",
    "SKILL_OBJECTIVE_KEYS",
    "TASK_DEFAULTS",
    "TASK_VIEWS",
    "SkillTrainingConfig",
    "default_config",
]

ALGORITHMS: dict[str, type[TabularAgent]] = {
    "QLearning": QLearning,
    "Sarsa": Sarsa,
    "QLambda": QLambda,
    "SarsaLambda": SarsaLambda,
}
#: The algorithms that take ``lam`` and ``trace``.
LAMBDA_ALGORITHMS = ("QLambda", "SarsaLambda")
#: Online training actions per skill in :func:`default_config`.
DEFAULT_MAX_ACTIONS = 20_000
#: Most actions per training episode (``max_steps``).
MAX_EPISODE_STEPS = 100
#: What a skill learns to do: ``"skill"`` (reward (1) with its shaping, on the varied starts)
#: or ``"task"`` (as its option, inside the task, on the task's cost; :mod:`.in_task`).
OBJECTIVES = ("skill", "task")
#: The views a skill can learn in the task with (``objective = "task"``): the options' views
#: but the commanded levels alone, which that objective has not been tried with.
TASK_VIEWS: tuple[str, ...] = tuple(v for v in OPTION_VIEWS if v != "commanded")
#: The skills that can learn in the task. ``lower`` is chosen there only at random, and every
#: run of it costs a re-lift: its task objective is not to lower.
IN_TASK_SKILLS = tuple(s for s in SKILLS if s != "lower")
#: Tasks of the gaits' hierarchy that measure the cost to go (``cost_tasks``).
COST_TASKS = 300
#: The keys of the skill objective (its starts, shaping and training episode length), which
#: the task objective does not train with.
SKILL_OBJECTIVE_KEYS = (
    "max_steps",
    "warmup_steps",
    "chain_prob",
    "chain_steps",
    "task_prob",
    "task_options",
    "continue_prob",
    "max_continues",
    "drop_penalty",
    "progress_clip",
    "grasp_bonus",
)
#: What the task objective changes in a skill's defaults: undiscounted costs in actions; a
#: ``q_init`` below the value of a run that the gaits' hierarchy then finishes, so an untried
#: action looks worse than the gait's there (but better than one that dropped the ball, which
#: costs a failed task); as many runs as the action budget allows.
TASK_DEFAULTS: dict[str, Any] = {"gamma": 1.0, "q_init": -100.0, "episodes": 100_000}


@dataclass(frozen=True)
class SkillTrainingConfig:
    """Everything that decides one skill's training run (all randomness from ``seed``).

    Attributes:
        algorithm: one of :data:`ALGORITHMS` (tabular TD agent).
        alpha: step size in [0, 1], float or schedule (per episode).
        gamma: discount factor in [0, 1].
        epsilon: exploration rate in [0, 1], float or schedule (per episode).
        lam: trace decay in [0, 1] (lambda agents only).
        trace: ``"accumulating"``, ``"replacing"`` or ``"dutch"`` (lambda agents only).
        q_init: initial Q value of every pair.
        episodes: online training episodes (>= 0).
        max_steps: actions per training episode before truncation (1..100).
        warmup_steps: a fresh start first plays ``0..warmup_steps`` random actions.
        chain_prob: probability that an episode starts where another skill's gait left the ball.
        chain_steps: that gait runs ``1..chain_steps`` actions.
        task_prob: probability that an episode starts where the hierarchy would hand the ball
            to the skill (a *task start*): from the seat with a random orientation, the
            hand-coded options run under the exploring rule policy for the lift and
            ``0..task_options`` further options
            (:class:`~dexgrip.training.skill_training_env.HierarchyHandOver`). Drawn before
            ``chain_prob``, which applies to the other episodes.
        task_options: most options after the lift in a task start.
        continue_prob: probability that an episode continues where the last one was truncated
            with the ball held (no reset; at most ``max_continues`` times in a row). Free
            varied starts: the skill's own end states, as when an option is chosen twice.
        max_continues: longest run of continued episodes.
        drop_penalty: added to the reward of the step that drops the ball (<= 0).
        progress_clip: rotations only: the progress term is clipped to +-``progress_clip``
            degrees per step (None = no clip). Reward (1) pays for any rotation while the ball
            is above the lift height, and rolling the ball off the tips turns it 25-90 degrees in
            one step just before it falls: without the clip agents learn to throw the ball. The
            hand-coded gaits never turn more than 22 degrees in one step.
        grasp_bonus: added to the reward when the commanded levels come back to the ``grasp``
            posture's at least 4 actions after the last such return (>= 0; 0 = off): shaping
            towards cycles through the grasp, where options can stop safely.
        demo_episodes: hand-coded rollouts that seed the table before learning (0 = none).
        demo_dataset: a Minari dataset of this skill's env (an id under
            ``MINARI_DATASETS_PATH`` or its folder; ``dexgrip record``) whose first
            ``demo_episodes`` episodes are the demonstrations instead of gait rollouts
            (:mod:`dexgrip.training.demonstrations`); None = play the gait.
        demo_sweeps: backward Q-learning sweeps over those rollouts.
        demo_alpha: step size of the demo sweeps in (0, 1].
        pause_tiebreak: after training, give the pause action (7, 7) a tiny bonus (1e-3) in
            every visited state where it still has ``q_init``, so that the frozen greedy policy
            holds still instead of trying an untried (random) action where nothing it tried
            was better than ``q_init``.
        max_actions: the budget of online training in environment actions: it stops after
            the episode in which the agent's actions reach this (None = ``episodes`` only).
            Demonstrations are not counted. A budget in actions, not seconds, keeps the result
            independent of the machine and its load.
        objective: ``"skill"`` (reward (1) with the shaping above, on the varied starts;
            the paper's) or ``"task"``: the skill learns as the option it is frozen into,
            inside the task among the gaits, paying -1 per low-level step and the task's
            measured cost to go from where it hands over (:mod:`dexgrip.training.in_task`).
            With ``"task"`` an episode is one run of the option, the demonstrations are runs
            of the gait as that option, and the keys of :data:`SKILL_OBJECTIVE_KEYS` set only
            the skill's own evaluation; ``lower`` cannot learn so.
        cost_tasks: ``"task"`` only: tasks of the gaits' hierarchy that measure the cost to go.
        observation: what the agent sees: ``"measured"`` (the env's observation, the level
            nearest each measured actor position, as in the paper), ``"commanded"`` (the
            commanded levels, ``info["levels"]``), ``"both"`` (24 levels) or ``"sensed"``
            (24 levels, then the ball's IR lift and IMU rate, binned). See
            :data:`~dexgrip.envs.observations.AGENT_VIEWS`.
        seed: seed of the agent, the env and the start sampler.
    """

    algorithm: str = "QLambda"
    alpha: float | Schedule = 0.2
    gamma: float = 0.9
    epsilon: float | Schedule = 0.1
    lam: float = 0.8
    trace: str = "replacing"
    q_init: float = 0.0
    episodes: int = 1000
    max_steps: int = SKILL_TRAINING_MAX_EPISODE_STEPS
    warmup_steps: int = 0
    chain_prob: float = 0.5
    chain_steps: int = CHAIN_STEPS
    task_prob: float = 0.0
    task_options: int = TASK_OPTIONS
    continue_prob: float = 0.0
    max_continues: int = MAX_CONTINUES
    drop_penalty: float = -10.0
    progress_clip: float | None = None
    grasp_bonus: float = 0.0
    demo_episodes: int = 0
    demo_dataset: str | None = None
    demo_sweeps: int = 3
    demo_alpha: float = 0.5
    pause_tiebreak: bool = True
    max_actions: int | None = None
    objective: str = "skill"
    cost_tasks: int = COST_TASKS
    observation: str = "measured"
    seed: int = 0

    def __post_init__(self) -> None:
        self._check_choices()
        self._check_integers()
        self._check_numbers()

    def _check_choices(self) -> None:
        """Algorithm, schedules, probabilities, observation view and trace kind."""
        if self.algorithm not in ALGORITHMS:
            raise ValueError(
                f"unknown algorithm {self.algorithm!r}; choose one of {sorted(ALGORITHMS)}"
            )
        as_schedule(self.alpha, "alpha")
        as_schedule(self.epsilon, "epsilon")
        for name in ("gamma", "lam", "chain_prob", "task_prob", "continue_prob"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
        check_view(self.observation)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.objective == "task" and self.demo_dataset is not None:
            raise ValueError(
                "objective='task' demonstrates the gait as the option in the task; a dataset "
                f"({self.demo_dataset!r}) holds skill episodes: set demo_dataset to None"
            )
        if self.objective == "task" and self.observation not in TASK_VIEWS:
            raise ValueError(
                f"objective='task' learns as an option seeing one of {TASK_VIEWS}, not "
                f"observation={self.observation!r}; set observation='both'"
            )
        if self.trace not in TRACE_KINDS:
            raise ValueError(f"trace must be one of {TRACE_KINDS}, got {self.trace!r}")

    def _check_integers(self) -> None:
        """Counts of episodes, steps and options within their bounds."""
        for name, low, high in (
            ("episodes", 0, None),
            ("max_steps", 1, MAX_EPISODE_STEPS),
            ("warmup_steps", 0, None),
            ("chain_steps", 1, None),
            ("task_options", 0, None),
            ("max_continues", 0, None),
            ("demo_episodes", 0, None),
            ("demo_sweeps", 0, None),
            ("cost_tasks", 1, None),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise ValueError(f"{name} must be an integer, got {v!r}")
            if v < low or (high is not None and v > high):
                bound = f">= {low}" if high is None else f"in {low}..{high}"
                raise ValueError(f"{name} must be {bound}, got {v}")

    def _check_numbers(self) -> None:
        """Rewards, clip, demo step, dataset id, action budget and seed."""
        for name in ("q_init", "drop_penalty", "demo_alpha", "grasp_bonus"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if self.progress_clip is not None and not (
            isinstance(self.progress_clip, int | float)
            and math.isfinite(self.progress_clip)
            and self.progress_clip > 0
        ):
            raise ValueError(f"progress_clip must be > 0 or None, got {self.progress_clip!r}")
        if self.grasp_bonus < 0:
            raise ValueError(f"grasp_bonus must be >= 0, got {self.grasp_bonus}")
        if self.drop_penalty > 0:
            raise ValueError(f"drop_penalty must be <= 0, got {self.drop_penalty}")
        if not 0.0 < self.demo_alpha <= 1.0:
            raise ValueError(f"demo_alpha must lie in (0, 1], got {self.demo_alpha}")
        if self.demo_dataset is not None and not isinstance(self.demo_dataset, str):
            raise ValueError(f"demo_dataset must be a dataset id, got {self.demo_dataset!r}")
        if self.max_actions is not None and (
            isinstance(self.max_actions, bool)
            or not isinstance(self.max_actions, int | np.integer)
            or self.max_actions < 1
        ):
            raise ValueError(f"max_actions must be an integer >= 1 or None, got {self.max_actions}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")

    def env_kwargs(self) -> dict[str, Any]:
        """The keywords of :func:`~dexgrip.training.skill_training_env.make_skill_env` this
        config sets: starts, shaping, episode length and the agent's view."""
        return {
            "warmup_steps": self.warmup_steps,
            "chain_prob": self.chain_prob,
            "chain_steps": self.chain_steps,
            "task_prob": self.task_prob,
            "task_options": self.task_options,
            "continue_prob": self.continue_prob,
            "max_continues": self.max_continues,
            "drop_penalty": self.drop_penalty,
            "progress_clip": self.progress_clip,
            "grasp_bonus": self.grasp_bonus,
            "max_steps": self.max_steps,
            "observation": self.observation,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (schedules as their ``to_dict``)."""
        out = asdict(self)
        for name in ("alpha", "epsilon"):
            v = getattr(self, name)
            out[name] = v if isinstance(v, int | float) else v.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SkillTrainingConfig:
        """Inverse of :meth:`to_dict`; unknown keys are a ``ValueError``."""
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if "time_budget_s" in unknown:
            raise ValueError(
                "time_budget_s is gone: skill budgets count environment actions; use "
                f"max_actions (default {DEFAULT_MAX_ACTIONS})"
            )
        if unknown:
            raise ValueError(f"unknown config keys {sorted(unknown)}; known: {sorted(known)}")
        kw = dict(data)
        for name in ("alpha", "epsilon"):
            if isinstance(kw.get(name), Mapping):
                kw[name] = schedule_from_dict(dict(kw[name]))
        return cls(**kw)


def default_config(skill: str, **overrides: Any) -> SkillTrainingConfig:
    """Tuned defaults for ``skill`` (``docs/skill_learning.md``) and its ``objective``
    (``overrides``, default ``"skill"``; ``"task"`` changes :data:`TASK_DEFAULTS`);
    ``overrides`` replace fields."""
    kind = skill_spec(skill).kind
    in_task = overrides.get("objective") == "task"
    if in_task and skill not in IN_TASK_SKILLS:
        raise ValueError(
            f"skill {skill} cannot learn in the task (objective='task'): it is chosen there "
            "only at random, and each run costs a re-lift; give it objective='skill' "
            f"([skill.{skill}] objective = 'skill')"
        )
    base = SkillTrainingConfig(
        algorithm="QLambda",
        alpha=0.2,
        gamma=0.95,
        epsilon=ExponentialDecay(0.2, 0.997, 0.02),
        lam=0.8,
        trace="replacing",
        episodes=3000,
        max_steps=SKILL_TRAINING_MAX_EPISODE_STEPS,
        warmup_steps=3,
        chain_prob=0.5,
        chain_steps=12,
        drop_penalty=-100.0,
        progress_clip=25.0,
        demo_episodes=100,
        demo_sweeps=3,
        max_actions=DEFAULT_MAX_ACTIONS,
        observation="both",
    )
    if kind == "lift":
        base = replace(base, max_steps=25, chain_prob=0.3)
    elif kind == "lower":
        base = replace(base, max_steps=25)
    else:
        base = replace(base, grasp_bonus=3.0, task_prob=0.5)
    if in_task:  # the skill objective's keys stay: the skill's own evaluation uses its starts
        base = replace(base, **TASK_DEFAULTS)
    return replace(base, **overrides)
