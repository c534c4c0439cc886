"""Hand-coded initial policies: demonstrations written into a skill agent's table before it
learns online, and the pause tie-break after it has learned.

Demonstrations are transitions ``(s, a, r, s', terminated)`` of the skill's training env,
replayed ``sweeps`` times, each rollout backwards, with one-step Q-learning updates
(:meth:`~dexgrip.agents.TabularAgent.q_learning_backup`). They come from either

- the hand-coded gait (:mod:`dexgrip.envs.scripted`) played on the training env, from its
  start distribution and with its rewards (:func:`seed_from_demonstrations`), or
- a Minari dataset of the skill's own env (``dexgrip/Skill-v0``, discrete observation;
  ``dexgrip record`` on the simulator, or episodes recorded on the real gripper over CAN in
  the same layout; :func:`seed_from_dataset`). Their rewards get the training env's shaping
  (:class:`~dexgrip.envs.shaping.SkillShaping`: grasp bonus, rotations' progress clip, drop
  penalty) and the agent sees the training env's view (:mod:`dexgrip.envs.observations`).

With ``q_init = 0`` the gait's action becomes greedy wherever it earned a positive return;
where it led to a drop its value turns negative.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip.agents import TabularAgent
from dexgrip.envs.actions import PAUSE_ACTION
from dexgrip.envs.observations import agent_observation
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.shaping import SkillShaping
from dexgrip.training.datasets import DatasetError, info_column, open_dataset

__all__ = [
    "PAUSE_ACTION",
    "PAUSE_BONUS",
    "dataset_rollouts",
    "prefer_pause_on_ties",
    "replay_backwards",
    "seed_from_dataset",
    "seed_from_demonstrations",
]

Transition = tuple[Any, int, float, Any, bool]
SKILL_ENV_ID = "dexgrip/Skill-v0"
#: What :func:`prefer_pause_on_ties` adds to ``Q(s, pause)``: below any learned difference.
PAUSE_BONUS = 1e-3


def _check_source(dataset: Any, skill: str, source: str) -> None:
    """The dataset must hold episodes of ``skill``'s env with the discrete observation."""
    meta = dataset.storage.metadata.get("dexgrip") or {}
    spec = dataset.env_spec
    env_id = meta.get("env_id") or (spec.id if spec is not None else None)
    kwargs = meta.get("env_kwargs") or (dict(spec.kwargs) if spec is not None else {})
    if env_id != SKILL_ENV_ID or kwargs.get("skill") != skill:
        raise DatasetError(
            f"dataset {source} holds {env_id} episodes of {kwargs.get('skill', 'no skill')!r}, "
            f"not {SKILL_ENV_ID} of {skill!r}; record one: dexgrip record --skill {skill}"
        )
    if kwargs.get("obs_mode", "discrete") != "discrete":
        raise DatasetError(
            f"dataset {source} has the {kwargs['obs_mode']} observation; tabular skills learn "
            "on levels: record with --obs-mode discrete"
        )


def _step_infos(infos: Mapping[str, Any], view: str, source: str) -> list[dict[str, Any]]:
    """Per step, the info entries that the agent's ``view`` is built from."""
    columns = {"levels": np.asarray(infos["levels"])}
    if view == "sensed":
        gyro = info_column(infos, "sensors", "gyro")
        if "lift" not in infos or gyro is None:
            raise DatasetError(
                f"dataset {source} has no IR lift and IMU rate in its infos for "
                "observation='sensed'; record it again with this dexgrip"
            )
        columns.update(lift=np.asarray(infos["lift"]), gyro=gyro)
    n = len(columns["levels"])
    return [{k: c[t] for k, c in columns.items()} for t in range(n)]


def _shaped(env: Any, episode: Any) -> np.ndarray:
    """The episode's rewards with the training env's shaping (:meth:`SkillShaping.shape`),
    step by step as the env would have paid them."""
    shaping = _shaping_of(env)
    infos = episode.infos
    levels = np.asarray(infos["levels"])[1:]
    dropped = np.asarray(infos["dropped"], dtype=bool)[1:]
    progress = info_column(infos, "reward_terms", "progress")
    progress = None if progress is None else progress.astype(np.float64)[1:]
    rewards, since_grasp = [], 0
    for t, (reward, term) in enumerate(zip(episode.rewards, episode.terminations, strict=True)):
        terms = {} if progress is None or np.isnan(progress[t]) else {"progress": progress[t]}
        info = {"levels": levels[t], "reward_terms": terms, "dropped": bool(dropped[t])}
        shaped, _, since_grasp = shaping.shape(float(reward), bool(term), info, since_grasp)
        rewards.append(float(shaped))
    return np.asarray(rewards, dtype=np.float64)


def _shaping_of(env: Any) -> SkillShaping:
    """The :class:`SkillShaping` wrapper inside the training env ``env``."""
    while not isinstance(env, SkillShaping):
        if not isinstance(env, gym.Wrapper):
            raise TypeError("the training env has no SkillShaping wrapper")
        env = env.env
    return env


def dataset_rollouts(
    dataset: Any, env: Any, agent: TabularAgent, skill: str, episodes: int, source: str = "dataset"
) -> list[list[Transition]]:
    """The first ``episodes`` episodes of ``dataset`` as ``(s, a, r, s', terminated)`` lists,
    states through ``agent.indexer`` of the training env's view, rewards shaped."""
    _check_source(dataset, skill, source)
    view = env.get_wrapper_attr("view")
    rollouts = []
    for episode in dataset.iterate_episodes(dataset.episode_indices[:episodes]):
        obs = np.asarray(episode.observations)
        infos = _step_infos(episode.infos, view, source)
        states = [agent.indexer(agent_observation(obs[t], infos[t], view)) for t in range(len(obs))]
        rewards = _shaped(env, episode)
        rollouts.append(
            [
                (states[t], int(a), float(rewards[t]), states[t + 1], bool(term))
                for t, (a, term) in enumerate(
                    zip(episode.actions, episode.terminations, strict=True)
                )
            ]
        )
    return rollouts


def replay_backwards(
    agent: TabularAgent, rollouts: list[list[Transition]], *, sweeps: int, alpha: float
) -> None:
    """``sweeps`` one-step Q-learning passes of step ``alpha`` over ``rollouts``, each
    rollout backwards, into ``agent``; each transition counts as one visit
    (:meth:`~dexgrip.agents.TabularAgent.count_visit`), however many sweeps replay it."""
    for traj in rollouts:
        for s, a, *_ in traj:
            agent.count_visit(s, a)
    for _ in range(sweeps):
        for traj in rollouts:
            for s, a, r, s2, term in reversed(traj):
                agent.q_learning_backup(s, a, r, s2, term, alpha)


def gait_rollouts(
    agent: TabularAgent, env: gym.Env, skill: str, episodes: int, seed: int
) -> list[list[Transition]]:
    """``episodes`` rollouts of ``skill``'s hand-coded gait on ``env`` (the first reset
    seeded with ``seed``), states through ``agent.indexer``."""
    policy = HandCodedSkill(skill)
    rollouts: list[list[Transition]] = []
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
        rollouts.append(traj)
    return rollouts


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
    """Write ``skill``'s hand-coded gait into ``agent`` (a hand-coded initial policy).

    Plays ``episodes`` rollouts of :class:`~dexgrip.envs.scripted.HandCodedSkill` on the
    training ``env`` (its starts and rewards, drop penalty included), then replays them
    (:func:`replay_backwards`). Returns ``{"transitions", "states", "steps_per_s"}``
    (``steps_per_s``: gait actions played per second).
    """
    t0 = time.perf_counter()
    rollouts = gait_rollouts(agent, env, skill, episodes, seed)
    dt = time.perf_counter() - t0
    n = sum(len(r) for r in rollouts)
    replay_backwards(agent, rollouts, sweeps=sweeps, alpha=alpha)
    return {"transitions": float(n), "states": float(agent.table.n_rows), "steps_per_s": n / dt}


def prefer_pause_on_ties(agent: TabularAgent, bonus: float = PAUSE_BONUS) -> int:
    """Add ``bonus`` to ``Q(s, pause)`` wherever it is still ``q_init``, so that a frozen
    greedy policy holds still where nothing it tried beat ``q_init``; returns rows changed."""
    return agent.add_bonus(PAUSE_ACTION, bonus)


def seed_from_dataset(
    agent: TabularAgent,
    env: Any,
    skill: str,
    source: str | os.PathLike[str],
    episodes: int,
    *,
    sweeps: int = 3,
    alpha: float = 0.5,
) -> dict[str, float]:
    """Seed ``agent``'s table from the first ``episodes`` episodes of the Minari dataset
    ``source`` (an id under ``MINARI_DATASETS_PATH`` or a dataset folder), for training on
    ``env`` (the training env: its observation and shaping). Returns
    ``{"transitions", "states", "episodes", "steps_per_s"}`` (transitions read per second)."""
    t0 = time.perf_counter()
    dataset = open_dataset(source)
    rollouts = dataset_rollouts(dataset, env, agent, skill, episodes, str(source))
    n = sum(len(r) for r in rollouts)
    dt = time.perf_counter() - t0
    replay_backwards(agent, rollouts, sweeps=sweeps, alpha=alpha)
    return {
        "transitions": float(n),
        "states": float(agent.table.n_rows),
        "episodes": float(len(rollouts)),
        "steps_per_s": n / dt if dt > 0 else float("inf"),
    }
