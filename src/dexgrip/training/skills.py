"""Learning the eight low-level skills well enough to freeze them as options.

The paper learns each skill with a tabular TD agent on ``dexgrip/Skill-v0`` (reward (1)). For
the hierarchy a skill must work from wherever the previous skill left the fingers and the ball,
turn the ball fast and almost never drop it. This module adds, on top of
:func:`dexgrip.training.train`:

- **Varied starts** (:class:`VariedStarts`, a Gymnasium wrapper): each episode begins either
  from the skill's own start posture after ``0..warmup_steps`` random actions, or - with
  probability ``chain_prob`` - from the end state of another skill's hand-coded gait played for
  ``1..chain_steps`` actions on the same gripper (``SkillEnv.continue_episode``), which is how
  options follow each other in the hierarchy.
- **A drop penalty and a progress clip** (shaping; the paper's reward has neither):
  ``drop_penalty`` is added to the reward of the step that loses the ball
  (``info["reward_terms"]["drop_penalty"]``), and the rotations' ``progress`` term is clipped
  to ``progress_clip`` degrees per step. Without them agents learn to roll the ball off the
  tips for a burst of rotation just before it falls.
- **Observation** ``"both"`` (default): the measured levels and the commanded levels
  (``info["levels"]``), 24 values. The measured levels alone alias the z gaits; run a frozen
  agent with :func:`skill_observation`.
- **Hand-coded initial policies** (the paper's future work): ``demo_episodes`` rollouts of the
  hand-coded gait (:mod:`dexgrip.envs.scripted`) from the same start distribution are replayed
  ``demo_sweeps`` times backwards with one-step Q-learning updates into the agent's table before
  online learning starts, so the greedy policy begins as the gait where the gait works and
  learns where it does not.

Entry points: :class:`SkillTrainingConfig` and :func:`default_config`, :func:`train_skill`,
:func:`evaluate_skill` (-> :class:`SkillMetrics`), :func:`evaluate_chain` (skills back to back),
:func:`train_skills` (parallel processes that die with their parent, agents returned through
``.npz`` files), and
``python -m dexgrip.training.skills OUT_DIR`` (train all, print the comparison table).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from dexgrip._atomic import atomic_write_json
from dexgrip.agents import QLambda, QLearning, Sarsa, SarsaLambda, TabularAgent, load_agent
from dexgrip.agents.schedules import (
    Constant,
    ExponentialDecay,
    Linear,
    Schedule,
    as_schedule,
    schedule_from_dict,
)
from dexgrip.agents.tabular import TRACE_KINDS
from dexgrip.constants import SKILLS
from dexgrip.envs.actions import N_ACTIONS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.envs.skills import skill_spec
from dexgrip.training.loop import Episodes, EpisodeStats, train
from dexgrip.training.workers import worker_pool

__all__ = [
    "ALGORITHMS",
    "OBSERVATIONS",
    "ROTATIONS",
    "ChainMetrics",
    "RandomPolicy",
    "SkillMetrics",
    "SkillResult",
    "SkillTrainingConfig",
    "VariedStarts",
    "default_config",
    "evaluate_chain",
    "evaluate_skill",
    "evaluation_starts",
    "make_agent",
    "make_skill_env",
    "prefer_pause_on_ties",
    "seed_from_demonstrations",
    "skill_observation",
    "train_skill",
    "train_skills",
]

ALGORITHMS: dict[str, type[TabularAgent]] = {
    "QLearning": QLearning,
    "Sarsa": Sarsa,
    "QLambda": QLambda,
    "SarsaLambda": SarsaLambda,
}
_LAMBDA_ALGORITHMS = ("QLambda", "SarsaLambda")
ROTATIONS: tuple[str, ...] = tuple(s for s in SKILLS if skill_spec(s).kind == "rotate")

#: Observations a skill agent can learn on. The measured levels alias the z gaits (the same
#: levels at two phases of the cycle, because a finger pressing on the ball stalls between
#: levels); the commanded levels are what the controller sends and are known on hardware too.
OBSERVATIONS: tuple[str, ...] = ("measured", "commanded", "both")

#: Goal of one evaluation episode: rotations turn this far (deg) in their direction.
GOAL_DEG = 45.0
#: ``lift`` reaches ``gamma`` + this (m); the ball is held at ~0.094 m, gamma is 0.083 m.
LIFT_GOAL_MARGIN = 0.005


def _check_schedule(value: float | Schedule, name: str) -> float | Schedule:
    as_schedule(value, name)
    return value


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
            ``0..task_options`` further options (:class:`VariedStarts`). Drawn before
            ``chain_prob``, which applies to the other episodes.
        task_options: most options after the lift in a task start.
        continue_prob: probability that an episode continues where the last one was truncated
            with the ball held (no reset; at most ``max_continues`` times in a row). Free
            varied starts: the skill's own end states, as when an option is chosen twice.
        max_continues: longest run of continued episodes.
        drop_penalty: added to the reward of the step that drops the ball (<= 0).
        progress_clip: rotations only: the progress term is clipped to +-``progress_clip``
            degrees per step (None = no clip). Reward (1) pays for any rotation while the ball
            is above gamma, and rolling the ball off the tips turns it 25-90 degrees in one
            step just before it falls: without the clip agents learn to throw the ball. The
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
        observation: what the agent sees: ``"measured"`` (the env's observation, the level
            nearest each measured actor position, as in the paper), ``"commanded"`` (the
            commanded levels, ``info["levels"]``) or ``"both"`` (24 levels). See
            :data:`OBSERVATIONS`.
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
    max_steps: int = 40
    warmup_steps: int = 0
    chain_prob: float = 0.5
    chain_steps: int = 30
    task_prob: float = 0.0
    task_options: int = 3
    continue_prob: float = 0.0
    max_continues: int = 3
    drop_penalty: float = -10.0
    progress_clip: float | None = None
    grasp_bonus: float = 0.0
    demo_episodes: int = 0
    demo_dataset: str | None = None
    demo_sweeps: int = 3
    demo_alpha: float = 0.5
    pause_tiebreak: bool = True
    max_actions: int | None = None
    observation: str = "measured"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(
                f"unknown algorithm {self.algorithm!r}; choose one of {sorted(ALGORITHMS)}"
            )
        _check_schedule(self.alpha, "alpha")
        _check_schedule(self.epsilon, "epsilon")
        for name in ("gamma", "lam", "chain_prob", "task_prob", "continue_prob"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        if self.trace not in TRACE_KINDS:
            raise ValueError(f"trace must be one of {TRACE_KINDS}, got {self.trace!r}")
        for name, low, high in (
            ("episodes", 0, None),
            ("max_steps", 1, 100),
            ("warmup_steps", 0, None),
            ("chain_steps", 1, None),
            ("task_options", 0, None),
            ("max_continues", 0, None),
            ("demo_episodes", 0, None),
            ("demo_sweeps", 0, None),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise ValueError(f"{name} must be an integer, got {v!r}")
            if v < low or (high is not None and v > high):
                bound = f">= {low}" if high is None else f"in {low}..{high}"
                raise ValueError(f"{name} must be {bound}, got {v}")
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


#: Online training actions per skill in :func:`default_config`.
DEFAULT_MAX_ACTIONS = 20_000


def default_config(skill: str, **overrides: Any) -> SkillTrainingConfig:
    """Tuned defaults for ``skill`` (``docs/skill_learning.md``); ``overrides`` replace fields."""
    kind = skill_spec(skill).kind
    base = SkillTrainingConfig(
        algorithm="QLambda",
        alpha=0.2,
        gamma=0.95,
        epsilon=ExponentialDecay(0.2, 0.997, 0.02),
        lam=0.8,
        trace="replacing",
        episodes=3000,
        max_steps=40,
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
    return replace(base, **overrides)


# --- envs -------------------------------------------------------------------------------------
#: Share of random options in a task start (the rest follow the rule policy).
TASK_EXPLORE = 0.3


def skill_observation(obs: np.ndarray, info: Mapping[str, Any], observation: str) -> np.ndarray:
    """The agent's view of a ``SkillEnv`` step: ``obs``, ``info["levels"]`` or both (24)."""
    if observation == "measured":
        return obs
    levels = np.asarray(info["levels"], dtype=np.int64)
    if observation == "commanded":
        return levels
    if observation == "both":
        return np.concatenate([np.asarray(obs, dtype=np.int64), levels])
    raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")


class VariedStarts(gym.Wrapper):
    """Start distribution, drop penalty and progress clip of skill training (module docstring).

    Chained starts play another skill's hand-coded gait on the same backend, then call
    ``SkillEnv.continue_episode``. Predecessors: the other rotations and ``lift`` for the
    rotations and ``lower``; ``lower`` (played until the ball is down) for ``lift``. A
    predecessor that drops the ball is redrawn (5 tries, then a fresh start).
    With probability ``task_prob`` an episode starts where the hierarchy would hand the ball
    to this skill: an :class:`~dexgrip.hierarchy.OrientEnv` on the same backend, started from
    the seat with a random orientation, runs the hand-coded options under the rule policy
    with :data:`TASK_EXPLORE` random choices (as in :mod:`dexgrip.training.qualify`) for the
    lift and ``0..task_options`` further options; the skill then continues from there if the
    ball is held and the task not yet done (5 tries, then a chained or fresh start), with the
    commanded levels and the ball pose the options left. The options and the high-level
    state are the defaults (gaits with their standard termination, 5 deg margins).
    With probability ``continue_prob`` an episode after a truncated one (ball held) goes on
    from where it stopped. ``info["start"]`` names the start: ``"fresh"``, ``"continue"``,
    ``"task"`` or the predecessor skill.
    """

    def __init__(
        self,
        env: SkillEnv,
        *,
        warmup_steps: int = 0,
        chain_prob: float = 0.0,
        chain_steps: int = 30,
        task_prob: float = 0.0,
        task_options: int = 3,
        continue_prob: float = 0.0,
        max_continues: int = 3,
        drop_penalty: float = 0.0,
        progress_clip: float | None = None,
        grasp_bonus: float = 0.0,
        observation: str = "measured",
    ) -> None:
        super().__init__(env)
        if not (math.isfinite(task_prob) and 0.0 <= task_prob <= 1.0):
            raise ValueError(f"task_prob must lie in [0, 1], got {task_prob!r}")
        is_int = isinstance(task_options, int | np.integer) and not isinstance(task_options, bool)
        if not (is_int and task_options >= 0):
            raise ValueError(f"task_options must be an integer >= 0, got {task_options!r}")
        self.task_prob = float(task_prob)
        self.task_options = int(task_options)
        self._task_env: Any = None
        self.grasp_bonus = float(grasp_bonus)
        self._grasp_levels: np.ndarray | None = None
        self._since_grasp = 0
        self.progress_clip = None if env.spec_.kind != "rotate" else progress_clip
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
        self.observation = observation
        if observation == "both":
            n = env.observation_space.nvec
            self.observation_space = gym.spaces.MultiDiscrete(np.concatenate([n, n]))
        self.continue_prob = float(continue_prob)
        self.max_continues = int(max_continues)
        self._alive = False
        self._continues = 0
        self.skill_env: SkillEnv = env
        self.warmup_steps = int(warmup_steps)
        self.chain_prob = float(chain_prob)
        self.chain_steps = int(chain_steps)
        self.drop_penalty = float(drop_penalty)
        skill = env.skill
        if skill == "lift":
            self.predecessors: tuple[str, ...] = ("lower",)
        else:
            self.predecessors = ("lift", *(s for s in ROTATIONS if s != skill))
        self._pred_envs: dict[str, SkillEnv] = {}
        self._rng = np.random.default_rng()
        if self.grasp_bonus:
            self.grasp_levels()  # before any episode: this reset disturbs nothing

    def _skill_env_kwargs(self) -> dict[str, float]:
        """The trained skill's env parameters, for the envs that prepare its starts."""
        env = self.skill_env
        return {
            "gamma": env.gamma,
            "max_height": env.max_height,
            "bottom_height": env.bottom_height,
        }

    def _pred_env(self, name: str) -> SkillEnv:
        env = self._pred_envs.get(name)
        if env is None:
            env = SkillEnv(name, backend=self.skill_env.backend, **self._skill_env_kwargs())
            self._pred_envs[name] = env
        return env

    def _chain(self) -> str | None:
        """Play a predecessor gait; its name if the ball ends as it should, else None."""
        name = self.predecessors[int(self._rng.integers(len(self.predecessors)))]
        env = self._pred_env(name)
        policy = HandCodedSkill(name)
        obs, _ = env.reset(seed=int(self._rng.integers(2**31 - 1)))
        policy.reset()
        if name == "lower":
            n = 60  # until the ball is down
        elif name == "lift":
            n = 10 + int(self._rng.integers(self.chain_steps + 1))
        else:
            n = 1 + int(self._rng.integers(self.chain_steps))
        for _ in range(n):
            obs, _, term, _, info = env.step(policy.act(obs))
            if info["dropped"]:
                return None
            if term:
                break
        if name == "lower" and not info["touching_bottom"]:
            return None
        if name != "lower" and not self.skill_env._in_hand(info["height"]):
            return None
        return name

    def _task_start(self) -> bool:
        """Play the hierarchy up to a hand-over (module docstring); whether the ball is held."""
        from dexgrip.hierarchy import OptionSet, OrientEnv
        from dexgrip.hierarchy.rule import ExploringRulePolicy

        if self._task_env is None:
            self._task_env = OrientEnv(
                OptionSet.hand_coded(),
                backend=self.skill_env.backend,
                skill_kwargs=self._skill_env_kwargs(),
            )
        env = self._task_env
        obs, info = env.reset(seed=int(self._rng.integers(2**31 - 1)))
        policy = ExploringRulePolicy(TASK_EXPLORE, int(self._rng.integers(2**31 - 1)))
        for _ in range(1 + int(self._rng.integers(self.task_options + 1))):
            obs, _, terminated, _, info = env.step(policy.act(obs, action_mask=info["action_mask"]))
            if info["dropped"] or terminated:  # lost, or the task is done: no hand-over
                return False
        return self.skill_env._in_hand(info["height"])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._alive = False
        start = "fresh"
        self._since_grasp = 0
        alive, self._alive = self._alive, False
        if (
            alive
            and self.continue_prob > 0
            and self._continues < self.max_continues
            and self.skill_env.skill != "lift"
            and self._rng.random() < self.continue_prob
        ):
            obs, info = self.skill_env.continue_episode()
            if self.skill_env._held:
                self._continues += 1
                info["start"] = "continue"
                return self._obs(obs, info), info
        self._continues = 0
        if self.task_prob > 0 and self._rng.random() < self.task_prob:
            for _ in range(5):
                if self._task_start():
                    obs, info = self.skill_env.continue_episode()
                    info["start"] = "task"
                    return self._obs(obs, info), info
        if self.chain_prob > 0 and self._rng.random() < self.chain_prob:
            for _ in range(5):
                name = self._chain()
                if name is not None:
                    obs, info = self.skill_env.continue_episode()
                    info["start"] = name
                    return self._obs(obs, info), info
        warm = int(self._rng.integers(self.warmup_steps + 1)) if self.warmup_steps else 0
        opts = dict(options or {})
        opts.setdefault("warmup_steps", warm)
        obs, info = self.env.reset(seed=int(self._rng.integers(2**31 - 1)), options=opts)
        info["start"] = start
        return self._obs(obs, info), info

    def _obs(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return skill_observation(obs, info, self.observation)

    def grasp_levels(self) -> np.ndarray:
        """Commanded levels of the ``grasp`` posture (read once from a reset to it)."""
        if self._grasp_levels is None:
            _, info = self.skill_env.reset(seed=0, options={"posture": "grasp"})
            self._grasp_levels = np.asarray(info["levels"]).copy()
            self._alive = False
        return self._grasp_levels

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, term, trunc, info = self.env.step(action)
        self._alive = not term
        if self.grasp_bonus and not term:
            self._since_grasp += 1
            if self._since_grasp >= 4 and np.array_equal(info["levels"], self.grasp_levels()):
                self._since_grasp = 0
                reward = float(reward) + self.grasp_bonus
                info["reward_terms"] = {**info["reward_terms"], "grasp_bonus": self.grasp_bonus}
        if self.progress_clip is not None:
            raw = info["reward_terms"].get("progress", 0.0)
            clipped = min(max(raw, -self.progress_clip), self.progress_clip)
            if clipped != raw:
                reward = float(reward) - raw + clipped
                info["reward_terms"] = {**info["reward_terms"], "progress": clipped}
        if self.drop_penalty and info["dropped"]:
            reward = float(reward) + self.drop_penalty
            info["reward_terms"] = {**info["reward_terms"], "drop_penalty": self.drop_penalty}
        return self._obs(obs, info), reward, term, trunc, info

    def close(self) -> None:
        for env in self._pred_envs.values():
            env.close()
        if self._task_env is not None:
            self._task_env.close()  # shares the backend, which it does not own
        super().close()


def make_skill_env(
    skill: str,
    *,
    warmup_steps: int = 0,
    chain_prob: float = 0.0,
    chain_steps: int = 30,
    task_prob: float = 0.0,
    task_options: int = 3,
    continue_prob: float = 0.0,
    max_continues: int = 3,
    drop_penalty: float = 0.0,
    progress_clip: float | None = None,
    grasp_bonus: float = 0.0,
    max_steps: int = 40,
    observation: str = "measured",
    env_kwargs: Mapping[str, Any] | None = None,
) -> gym.Env:
    """``SkillEnv(skill, **env_kwargs)`` in :class:`VariedStarts` and a ``max_steps`` time limit."""
    env = SkillEnv(skill, **dict(env_kwargs or {}))
    wrapped = VariedStarts(
        env,
        warmup_steps=warmup_steps,
        chain_prob=chain_prob,
        chain_steps=chain_steps,
        task_prob=task_prob,
        task_options=task_options,
        continue_prob=continue_prob,
        max_continues=max_continues,
        drop_penalty=drop_penalty,
        progress_clip=progress_clip,
        grasp_bonus=grasp_bonus,
        observation=observation,
    )
    return gym.wrappers.TimeLimit(wrapped, max_episode_steps=max_steps)


def make_agent(env: gym.Env, config: SkillTrainingConfig) -> TabularAgent:
    """A fresh agent of ``config.algorithm`` for ``env``'s spaces."""
    cls = ALGORITHMS[config.algorithm]
    kw: dict[str, Any] = {
        "alpha": config.alpha,
        "gamma": config.gamma,
        "epsilon": config.epsilon,
        "q_init": config.q_init,
        "seed": config.seed,
    }
    if config.algorithm in _LAMBDA_ALGORITHMS:
        kw.update(lam=config.lam, trace=config.trace)
    return cls(env.observation_space, env.action_space, **kw)


# --- hand-coded initial policies --------------------------------------------------------------
def seed_from_demonstrations(
    agent: TabularAgent,
    env: gym.Env,
    skill: str,
    episodes: int,
    *,
    sweeps: int = 3,
    alpha: float = 0.5,
    seed: int = 0,
) -> dict[str, float]:
    """Write the hand-coded gait into ``agent``'s table (a hand-coded initial policy).

    Plays ``episodes`` rollouts of :class:`~dexgrip.envs.scripted.HandCodedSkill` on ``env``
    (its start distribution and rewards, drop penalty included), then replays the transitions
    ``sweeps`` times, each rollout backwards, with one-step Q-learning updates of step
    ``alpha``. With ``q_init = 0`` the gait's action becomes greedy wherever it earned a
    positive return; where it led to a drop its value turns negative. Returns
    ``{"transitions", "states", "steps_per_s"}``.
    """
    policy = HandCodedSkill(skill)
    rollouts: list[list[tuple[int, int, float, int, bool]]] = []
    t0 = time.perf_counter()
    n = 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        policy.reset()
        s = agent.indexer(obs)
        traj = []
        while True:
            a = policy.act(obs)
            obs, r, term, trunc, _ = env.step(a)
            s2 = agent.indexer(obs)
            traj.append((s, a, float(r), s2, bool(term)))
            s = s2
            if term or trunc:
                break
        n += len(traj)
        rollouts.append(traj)
    dt = time.perf_counter() - t0
    table = agent.table
    g = agent.gamma
    for _ in range(sweeps):
        for traj in rollouts:
            for s, a, r, s2, term in reversed(traj):
                row = table.row(s)
                q = float(table.values(row)[a])
                nxt = 0.0 if term else float(table.values(table.find(s2)).max())
                table.add_one(row, a, alpha * (r + g * nxt - q))
    return {"transitions": float(n), "states": float(table.n_rows), "steps_per_s": n / dt}


PAUSE_ACTION = N_ACTIONS - 1  # (7, 7)
PAUSE_BONUS = 1e-3


def prefer_pause_on_ties(agent: TabularAgent, bonus: float = PAUSE_BONUS) -> int:
    """Add ``bonus`` to ``Q(s, pause)`` wherever it is still ``q_init``; returns rows changed."""
    table = agent.table
    changed = 0
    for row in range(table.n_rows):
        q = table.values(row)
        if q[PAUSE_ACTION] == np.float32(agent.q_init):
            table.add_one(row, PAUSE_ACTION, bonus)
            changed += 1
    return changed


# --- training ---------------------------------------------------------------------------------
@dataclass
class SkillResult:
    """A trained skill: the agent, its online training episodes and what it cost."""

    skill: str
    agent: TabularAgent
    episodes: Episodes
    wall_seconds: float
    """Wall time of demonstrations + online training, s."""
    config: SkillTrainingConfig
    env_steps: int = 0
    """Low-level actions taken in training (demonstrations included; starts excluded)."""
    demo: dict[str, float] = field(default_factory=dict)
    path: Path | None = None


def train_skill(
    skill: str,
    config: SkillTrainingConfig | None = None,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    callback: Callable[[EpisodeStats], bool | None] | None = None,
) -> SkillResult:
    """Train one skill with ``config`` (default: :func:`default_config`).

    ``env_kwargs`` go to ``SkillEnv`` (e.g. ``gamma``, ``epsilon``, ``lateral_modes``);
    ``callback`` as in :func:`dexgrip.training.train` (return ``False`` to stop).
    """
    skill_spec(skill)
    cfg = default_config(skill) if config is None else config
    env = make_skill_env(
        skill,
        warmup_steps=cfg.warmup_steps,
        chain_prob=cfg.chain_prob,
        chain_steps=cfg.chain_steps,
        task_prob=cfg.task_prob,
        task_options=cfg.task_options,
        continue_prob=cfg.continue_prob,
        max_continues=cfg.max_continues,
        drop_penalty=cfg.drop_penalty,
        progress_clip=cfg.progress_clip,
        grasp_bonus=cfg.grasp_bonus,
        max_steps=cfg.max_steps,
        observation=cfg.observation,
        env_kwargs=env_kwargs,
    )
    agent = make_agent(env, cfg)
    agent.labels["skill"] = skill  # saved with it: an option set checks it is used for this skill
    t0 = time.perf_counter()
    demo: dict[str, float] = {}
    try:
        if cfg.demo_episodes and cfg.demo_dataset is not None:
            from dexgrip.training.demonstrations import seed_from_dataset

            demo = seed_from_dataset(
                agent,
                env,
                skill,
                cfg.demo_dataset,
                cfg.demo_episodes,
                sweeps=cfg.demo_sweeps,
                alpha=cfg.demo_alpha,
            )
        elif cfg.demo_episodes:
            demo = seed_from_demonstrations(
                agent,
                env,
                skill,
                cfg.demo_episodes,
                sweeps=cfg.demo_sweeps,
                alpha=cfg.demo_alpha,
                seed=cfg.seed + 7919,
            )
        spent = 0  # online actions

        def cb(stats: EpisodeStats) -> bool | None:
            nonlocal spent
            spent += stats.length
            if callback is not None and callback(stats) is False:
                return False
            if cfg.max_actions is not None and spent >= cfg.max_actions:
                return False
            return None

        res = train(env, agent, cfg.episodes, seed=cfg.seed, callback=cb)
        if cfg.pause_tiebreak:
            prefer_pause_on_ties(agent)
    finally:
        env.close()
    wall = time.perf_counter() - t0
    steps = int(res.lengths.sum()) + int(demo.get("transitions", 0))
    return SkillResult(skill, agent, res, wall, cfg, env_steps=steps, demo=demo)


def _train_worker(
    skill: str, config: dict[str, Any], env_kwargs: dict[str, Any] | None, out_dir: str
) -> dict[str, Any]:
    """Process-pool entry: train, save the agent, return plain data (no agent objects)."""
    cfg = SkillTrainingConfig.from_dict(config)
    res = train_skill(skill, cfg, env_kwargs=env_kwargs)
    path = Path(out_dir) / f"{skill}.npz"
    res.agent.save(path)
    meta = {
        "skill": skill,
        "config": cfg.to_dict(),
        "wall_seconds": res.wall_seconds,
        "env_steps": res.env_steps,
        "demo": res.demo,
        "episodes": len(res.episodes),
    }
    atomic_write_json(path.with_suffix(".json"), meta)
    return {
        "skill": skill,
        "path": str(path),
        "returns": res.episodes.returns,
        "lengths": res.episodes.lengths,
        "wall_seconds": res.wall_seconds,
        "env_steps": res.env_steps,
        "demo": res.demo,
    }


def train_skills(
    skills: Iterable[str],
    configs: Mapping[str, SkillTrainingConfig] | None = None,
    *,
    out_dir: str | os.PathLike[str],
    workers: int = 2,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict[str, SkillResult]:
    """Train several skills in ``workers`` spawned processes.

    Each worker saves its agent as ``out_dir/SKILL.npz`` (+ ``SKILL.json``: config, wall time);
    the parent loads them back with :func:`dexgrip.agents.load_agent`. Skills without an entry
    in ``configs`` use :func:`default_config`. Returns skill -> :class:`SkillResult`, in the
    order of ``skills``.
    """
    names = list(skills)
    for s in names:
        skill_spec(s)
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate skills in {names}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    configs = dict(configs or {})
    unknown = set(configs) - set(names)
    if unknown:
        raise ValueError(f"configs for skills not being trained: {sorted(unknown)}")
    cfgs = {s: configs.get(s) or default_config(s) for s in names}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    kw = None if env_kwargs is None else dict(env_kwargs)
    with worker_pool(min(workers, len(names)) or 1) as pool:
        futures = {s: pool.submit(_train_worker, s, cfgs[s].to_dict(), kw, str(out)) for s in names}
        raw = {s: f.result() for s, f in futures.items()}
    results: dict[str, SkillResult] = {}
    for s in names:
        r = raw[s]
        agent = load_agent(r["path"])
        assert isinstance(agent, TabularAgent)
        eps = Episodes.from_lists(list(r["returns"]), list(r["lengths"]))
        results[s] = SkillResult(
            s, agent, eps, r["wall_seconds"], cfgs[s], r["env_steps"], r["demo"], Path(r["path"])
        )
    return results


# --- evaluation -------------------------------------------------------------------------------
class RandomPolicy:
    """Uniformly random actions from a seeded generator (the baseline)."""

    def __init__(self, seed: int | None = None, n_actions: int = N_ACTIONS) -> None:
        self.rng = np.random.default_rng(seed)
        self.n_actions = n_actions

    def act(self, obs: Any = None, greedy: bool = True) -> int:
        return int(self.rng.integers(self.n_actions))


@dataclass(frozen=True)
class SkillMetrics:
    """Greedy-policy results of one skill over ``episodes`` evaluation episodes.

    ``progress_per_action``: degrees turned about the skill's axis per action (rotations),
    mm of height gained per action (``lift``), mm descended per action (``lower``), over all
    actions of all episodes. ``success_rate``: episodes that reached the goal without a drop
    (rotations: ``GOAL_DEG`` turned; ``lift``: ``gamma + LIFT_GOAL_MARGIN`` reached; ``lower``:
    ball on the seat without a fall). ``actions_to_goal``: median over successful episodes.
    """

    skill: str
    episodes: int
    reward_per_step: float
    progress_per_action: float
    drop_rate: float
    success_rate: float
    actions_to_goal: float
    mean_length: float
    unit: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluation_starts(config: SkillTrainingConfig) -> dict[str, Any]:
    """``evaluate_skill`` keywords for a skill trained with ``config``: its episode length and
    task starts (chains stay ``evaluate_skill``'s longer ones), plus ``observation``."""
    return {
        "max_steps": config.max_steps,
        "task_prob": config.task_prob,
        "task_options": config.task_options,
        "observation": config.observation,
    }


def evaluate_skill(
    skill: str,
    policy: Any,
    episodes: int,
    *,
    seed: int,
    warmup_steps: int = 3,
    chain_prob: float = 0.5,
    chain_steps: int = 30,
    task_prob: float = 0.0,
    task_options: int = 3,
    max_steps: int = 40,
    observation: str = "measured",
    env_kwargs: Mapping[str, Any] | None = None,
) -> SkillMetrics:
    """Run ``policy`` (``act(obs, greedy=True)``; ``reset()`` called per episode if it has one)
    on ``skill`` from varied starts (same sampler as training, no drop penalty; by default
    longer chains and no task starts: :func:`evaluation_starts` gives a config's).
    ``observation`` must be what the policy was trained on (``config.observation``).

    Reward per step is the paper's (reward (1)); see :class:`SkillMetrics` for the rest.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    spec = skill_spec(skill)
    env = make_skill_env(
        skill,
        warmup_steps=warmup_steps,
        chain_prob=chain_prob,
        chain_steps=chain_steps,
        task_prob=task_prob,
        task_options=task_options,
        max_steps=max_steps,
        observation=observation,
        env_kwargs=env_kwargs,
    )
    base: SkillEnv = env.unwrapped  # type: ignore[assignment]
    rps, to_goal = [], []
    total_progress = 0.0
    total_actions = drops = successes = 0
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=seed if i == 0 else None)
            if hasattr(policy, "reset"):
                policy.reset()
            h0 = info["height"]
            ret, turned, steps, dropped, goal_at = 0.0, 0.0, 0, False, -1
            while True:
                obs, r, term, trunc, info = env.step(policy.act(obs, greedy=True))
                steps += 1
                ret += float(r)
                turned += info["angle_change"]
                dropped |= bool(info["dropped"])
                if goal_at < 0 and not dropped:
                    if spec.kind == "rotate":
                        hit = turned >= GOAL_DEG
                    elif spec.kind == "lift":
                        hit = info["height"] >= base.gamma + LIFT_GOAL_MARGIN
                    else:
                        hit = bool(term)
                    if hit:
                        goal_at = steps
                if term or trunc:
                    break
            if spec.kind == "rotate":
                total_progress += turned
            elif spec.kind == "lift":
                total_progress += 1000.0 * (info["height"] - h0)
            else:
                total_progress += 1000.0 * max(h0 - info["height"], 0.0)
            total_actions += steps
            rps.append(ret / steps)
            drops += dropped
            if goal_at > 0 and not dropped:
                successes += 1
                to_goal.append(goal_at)
    finally:
        env.close()
    return SkillMetrics(
        skill=skill,
        episodes=episodes,
        reward_per_step=float(np.mean(rps)),
        progress_per_action=total_progress / total_actions,
        drop_rate=drops / episodes,
        success_rate=successes / episodes,
        actions_to_goal=float(np.median(to_goal)) if to_goal else float("nan"),
        mean_length=total_actions / episodes,
        unit="deg" if spec.kind == "rotate" else "mm",
    )


# keep the schedule names importable from here for configs written in Python
_SCHEDULES = (Constant, Linear, ExponentialDecay)


@dataclass(frozen=True)
class ChainMetrics:
    """Rotation skills run back to back on one gripper, as options in the hierarchy.

    ``drop_rate`` is drops per option run; ``progress_per_action`` maps each skill to the
    degrees it turned about its own axis per action while it ran.
    """

    episodes: int
    options: int
    drops: int
    drop_rate: float
    actions: int
    progress_per_action: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate_chain(
    policies: Mapping[str, Any],
    episodes: int,
    *,
    seed: int,
    options_per_episode: int = 10,
    option_steps: tuple[int, int] = (5, 40),
    observation: str | Mapping[str, str] = "measured",
    end_at_grasp: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
) -> ChainMetrics:
    """Run randomly chosen rotation skills back to back from ``grasp``.

    Each episode plays up to ``options_per_episode`` options, each a skill drawn uniformly from
    the rotations in ``policies`` and run greedily for ``option_steps[0]..option_steps[1]``
    actions from where the previous one left the gripper (``SkillEnv.continue_episode``); a
    drop ends the episode. ``observation``: one mode for all skills or skill -> mode.
    ``end_at_grasp``: an option instead ends at the first step, after at least
    ``option_steps[0]`` actions, at which the commanded levels are back at the ``grasp``
    posture's (at the latest after ``option_steps[1]`` actions), so the next option starts
    from the posture every skill was seeded from.
    """
    names = [s for s in policies if skill_spec(s).kind == "rotate"]
    if not names:
        raise ValueError("evaluate_chain needs at least one rotation skill in policies")
    lo, hi = option_steps
    if not 1 <= lo <= hi:
        raise ValueError(f"option_steps must satisfy 1 <= low <= high, got {option_steps}")
    rng = np.random.default_rng(seed)
    kw = dict(env_kwargs or {})
    first = SkillEnv(names[0], **kw)
    envs = {names[0]: first}
    for s in names[1:]:
        envs[s] = SkillEnv(s, backend=first.backend, **kw)
    turned = dict.fromkeys(names, 0.0)
    acts = dict.fromkeys(names, 0)
    options = drops = 0
    try:
        for _ in range(episodes):
            _, info0 = first.reset(seed=int(rng.integers(2**31 - 1)))
            grasp_levels = np.asarray(info0["levels"]).copy()
            for _ in range(options_per_episode):
                skill = names[int(rng.integers(len(names)))]
                env, policy = envs[skill], policies[skill]
                if hasattr(policy, "reset"):
                    policy.reset()
                mode = observation if isinstance(observation, str) else observation[skill]
                obs, info = env.continue_episode()
                obs = skill_observation(obs, info, mode)
                options += 1
                dropped = False
                n = hi if end_at_grasp else int(rng.integers(lo, hi + 1))
                for k in range(n):
                    obs, _, term, _, info = env.step(policy.act(obs, greedy=True))
                    obs = skill_observation(obs, info, mode)
                    turned[skill] += info["angle_change"]
                    acts[skill] += 1
                    if term:
                        dropped = bool(info["dropped"])
                        break
                    if (
                        end_at_grasp
                        and k + 1 >= lo
                        and np.array_equal(info["levels"], grasp_levels)
                    ):
                        break
                if dropped:
                    drops += 1
                    break
    finally:
        for env in envs.values():
            env.close()
    return ChainMetrics(
        episodes=episodes,
        options=options,
        drops=drops,
        drop_rate=drops / max(options, 1),
        actions=sum(acts.values()),
        progress_per_action={s: turned[s] / acts[s] if acts[s] else float("nan") for s in names},
    )


# --- command line -----------------------------------------------------------------------------
def _fmt(m: SkillMetrics) -> str:
    return (
        f"{m.reward_per_step:6.2f} | {m.progress_per_action:5.2f} | {m.drop_rate:4.2f} | "
        f"{m.success_rate:4.2f}"
    )


def main(argv: list[str] | None = None) -> None:
    """Train skills in parallel, evaluate learned vs random vs hand-coded, print a table."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m dexgrip.training.skills",
        description="Train low-level skills with their default configs and evaluate them",
    )
    parser.add_argument("out_dir", help="folder for SKILL.npz, SKILL.json and results.json")
    parser.add_argument("--skills", default="all", help="comma-separated names or 'all'")
    parser.add_argument("--workers", type=int, default=2, help="parallel training processes")
    parser.add_argument("--eval-episodes", type=int, default=30, help="episodes per policy")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--eval-seed", type=int, default=123, help="evaluation seed")
    parser.add_argument("--max-actions", type=int, default=None, help="override max_actions")
    parser.add_argument("--no-demos", action="store_true", help="no hand-coded initial policy")
    parser.add_argument("--observation", choices=OBSERVATIONS, default=None, help="agent's view")
    args = parser.parse_args(argv)
    names = list(SKILLS) if args.skills == "all" else args.skills.split(",")
    over: dict[str, Any] = {"seed": args.seed}
    if args.max_actions is not None:
        over["max_actions"] = args.max_actions
    if args.no_demos:
        over["demo_episodes"] = 0
    if args.observation is not None:
        over["observation"] = args.observation
    configs = {s: default_config(s, **over) for s in names}
    t0 = time.perf_counter()
    results = train_skills(names, configs, out_dir=args.out_dir, workers=args.workers)
    train_wall = time.perf_counter() - t0
    report: dict[str, Any] = {"train_wall_seconds": train_wall, "skills": {}}
    print(f"trained {len(names)} skills in {train_wall:.0f} s wall ({args.workers} workers)")
    print(
        "| skill | start | policy | reward/step | deg or mm/action | drop rate | success |"
        " train s | env steps |"
    )
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for s in names:
        res = results[s]
        entry: dict[str, Any] = {
            "wall_seconds": res.wall_seconds,
            "env_steps": res.env_steps,
            "states": res.agent.table.n_rows,
            "memory_bytes": res.agent.memory_bytes(),
        }
        for dist, kw in (("varied", {}), ("grasp", {"warmup_steps": 0, "chain_prob": 0.0})):
            for pname, policy in (
                ("learned", res.agent),
                ("random", RandomPolicy(args.eval_seed)),
                ("hand-coded", HandCodedSkill(s)),
            ):
                obs_mode = res.config.observation if pname == "learned" else "measured"
                m = evaluate_skill(
                    s, policy, args.eval_episodes, seed=args.eval_seed, observation=obs_mode, **kw
                )
                entry[f"{dist}/{pname}"] = m.to_dict()
                cost = f"{res.wall_seconds:.0f} | {res.env_steps}" if pname == "learned" else "|"
                print(f"| {s} | {dist} | {pname} | {_fmt(m)} | {cost} |", flush=True)
        report["skills"][s] = entry
    rot = [s for s in names if s in ROTATIONS]
    if rot:
        learned_obs = {s: results[s].config.observation for s in rot}
        for pname, pols, modes in (
            ("learned", {s: results[s].agent for s in rot}, learned_obs),
            ("hand-coded", {s: HandCodedSkill(s) for s in rot}, "measured"),
        ):
            for key, steps, at_grasp in (("chain", (5, 40), False), ("chain_grasp", (4, 40), True)):
                c = evaluate_chain(
                    pols,
                    args.eval_episodes,
                    seed=args.eval_seed,
                    observation=modes,
                    option_steps=steps,
                    end_at_grasp=at_grasp,
                )
                report[f"{key}/{pname}"] = c.to_dict()
                per = ", ".join(f"{k} {v:.2f}" for k, v in c.progress_per_action.items())
                print(f"{key} {pname}: {c.drops}/{c.options} options dropped; deg/action: {per}")
    atomic_write_json(Path(args.out_dir) / "results.json", report)


if __name__ == "__main__":
    main()
