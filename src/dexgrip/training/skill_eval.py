"""Evaluating skill policies: one skill from varied starts (:func:`evaluate_skill`) and the
rotations back to back as options (:func:`evaluate_chain`), greedy, on reward (1)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dexgrip.constants import MM_PER_M
from dexgrip.envs.actions import N_ACTIONS
from dexgrip.envs.observations import agent_observation
from dexgrip.envs.skill_env import SEED_BOUND, SkillEnv
from dexgrip.envs.skills import skill_spec
from dexgrip.envs.starts import CHAIN_STEPS, TASK_OPTIONS
from dexgrip.registration import SKILL_TRAINING_MAX_EPISODE_STEPS
from dexgrip.training.skill_config import SkillTrainingConfig
from dexgrip.training.skill_training_env import make_skill_env

__all__ = [
    "EVAL_SEED_OFFSET",
    "GOAL_DEG",
    "LIFT_GOAL_MARGIN",
    "ChainMetrics",
    "RandomPolicy",
    "SkillMetrics",
    "evaluate_chain",
    "evaluate_skill",
    "evaluation_starts",
]

#: A run evaluates with its seed plus this, so evaluation starts differ from training's.
EVAL_SEED_OFFSET = 10_000
#: Goal of one evaluation episode: rotations turn this far (deg) in their direction.
GOAL_DEG = 45.0
#: ``lift`` reaches ``lift_height`` + this (m); the ball is held at ~0.094 m, the lift height
#: is 0.083 m.
LIFT_GOAL_MARGIN = 0.005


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
    (rotations: ``GOAL_DEG`` turned; ``lift``: ``lift_height + LIFT_GOAL_MARGIN`` reached;
    ``lower``: ball on the seat without a fall). ``actions_to_goal``: median over successful
    episodes.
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


@dataclass(frozen=True)
class _Episode:
    """One evaluation episode: its mean reward, progress (deg or mm), actions, drop, goal."""

    reward_per_step: float
    progress: float
    actions: int
    dropped: bool
    goal_at: int


def _reached(kind: str, turned: float, info: Mapping[str, Any], term: bool, goal: float) -> bool:
    """Whether an undropped episode of a ``kind`` skill is at its goal (``goal``: the lift's
    height in m)."""
    if kind == "rotate":
        return turned >= GOAL_DEG
    if kind == "lift":
        return bool(info["height"] >= goal)
    return bool(term)


def _run_episode(env: Any, policy: Any, kind: str, goal: float, seed: int | None) -> _Episode:
    obs, info = env.reset(seed=seed)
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
        if goal_at < 0 and not dropped and _reached(kind, turned, info, term, goal):
            goal_at = steps
        if term or trunc:
            break
    if kind == "rotate":
        progress = turned
    elif kind == "lift":
        progress = MM_PER_M * (info["height"] - h0)
    else:
        progress = MM_PER_M * max(h0 - info["height"], 0.0)
    return _Episode(ret / steps, progress, steps, dropped, goal_at)


def evaluate_skill(
    skill: str,
    policy: Any,
    episodes: int,
    *,
    seed: int,
    warmup_steps: int = 3,
    chain_prob: float = 0.5,
    chain_steps: int = CHAIN_STEPS,
    task_prob: float = 0.0,
    task_options: int = TASK_OPTIONS,
    max_steps: int = SKILL_TRAINING_MAX_EPISODE_STEPS,
    observation: str = "measured",
    env_kwargs: Mapping[str, Any] | None = None,
) -> SkillMetrics:
    """Run ``policy`` (``act(obs, greedy=True)``; ``reset()`` called per episode if it has one)
    on ``skill`` from varied starts (same sampler as training, no shaping; by default longer
    chains and no task starts: :func:`evaluation_starts` gives a config's).
    ``observation`` must be what the policy was trained on (``config.observation``).

    Reward per step is the paper's (reward (1)); see :class:`SkillMetrics` for the rest.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    kind = skill_spec(skill).kind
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
    goal = base.lift_height + LIFT_GOAL_MARGIN
    try:
        runs = [
            _run_episode(env, policy, kind, goal, seed if i == 0 else None) for i in range(episodes)
        ]
    finally:
        env.close()
    wins = [e.goal_at for e in runs if e.goal_at > 0 and not e.dropped]
    actions = sum(e.actions for e in runs)
    return SkillMetrics(
        skill=skill,
        episodes=episodes,
        reward_per_step=float(np.mean([e.reward_per_step for e in runs])),
        progress_per_action=_sum(e.progress for e in runs) / actions,
        drop_rate=sum(e.dropped for e in runs) / episodes,
        success_rate=len(wins) / episodes,
        actions_to_goal=float(np.median(wins)) if wins else float("nan"),
        mean_length=actions / episodes,
        unit="deg" if kind == "rotate" else "mm",
    )


def _sum(values: Any) -> float:
    """Left-to-right float sum from 0.0 (the order a running total adds in)."""
    total = 0.0
    for v in values:
        total += v
    return total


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


class _Chain:
    """The state of :func:`evaluate_chain`: one env per rotation on a shared backend."""

    def __init__(self, names: list[str], env_kwargs: Mapping[str, Any] | None) -> None:
        kw = dict(env_kwargs or {})
        self.first = SkillEnv(names[0], **kw)
        self.envs = {names[0]: self.first}
        for s in names[1:]:
            self.envs[s] = SkillEnv(s, backend=self.first.backend, **kw)
        self.turned = dict.fromkeys(names, 0.0)
        self.acts = dict.fromkeys(names, 0)
        self.options = self.drops = 0

    def run_option(
        self, skill: str, policy: Any, view: str, steps: tuple[int, int], grasp: np.ndarray | None
    ) -> bool:
        """Run ``policy`` as an option from where the gripper is; whether it dropped the ball.

        ``steps = (low, n)``: it runs ``n`` actions, or - with ``grasp`` levels - ends at the
        first step after at least ``low`` at which the commanded levels are ``grasp``.
        """
        env = self.envs[skill]
        if hasattr(policy, "reset"):
            policy.reset()
        obs, info = env.continue_episode()
        obs = agent_observation(obs, info, view)
        self.options += 1
        lo, n = steps
        for k in range(n):
            obs, _, term, _, info = env.step(policy.act(obs, greedy=True))
            obs = agent_observation(obs, info, view)
            self.turned[skill] += info["angle_change"]
            self.acts[skill] += 1
            if term:
                return bool(info["dropped"])
            if grasp is not None and k + 1 >= lo and np.array_equal(info["levels"], grasp):
                return False
        return False

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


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
    drop ends the episode. ``observation``: one view for all skills or skill -> view.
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
    chain = _Chain(names, env_kwargs)
    try:
        for _ in range(episodes):
            _, info0 = chain.first.reset(seed=int(rng.integers(SEED_BOUND)))
            grasp = np.asarray(info0["levels"]).copy()
            for _ in range(options_per_episode):
                skill = names[int(rng.integers(len(names)))]
                view = observation if isinstance(observation, str) else observation[skill]
                n = hi if end_at_grasp else int(rng.integers(lo, hi + 1))
                at_grasp = grasp if end_at_grasp else None
                if chain.run_option(skill, policies[skill], view, (lo, n), at_grasp):
                    chain.drops += 1
                    break
    finally:
        chain.close()
    acts, turned = chain.acts, chain.turned
    return ChainMetrics(
        episodes=episodes,
        options=chain.options,
        drops=chain.drops,
        drop_rate=chain.drops / max(chain.options, 1),
        actions=sum(acts.values()),
        progress_per_action={s: turned[s] / acts[s] if acts[s] else float("nan") for s in names},
    )
