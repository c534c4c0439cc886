"""Demonstrations read from a Minari dataset instead of played: the skill trainer's hand-coded
initial policy from recorded episodes (``dexgrip record`` on the simulator, or episodes
recorded on the real gripper over CAN in the same layout).

The episodes are those of the skill's own env (``dexgrip/Skill-v0``, discrete observation).
Their rewards get the training env's shaping, as :class:`~dexgrip.training.skills.VariedStarts`
gives it online: the grasp bonus (commanded levels back at the ``grasp`` posture's at least 4
actions after the last return), the rotations' progress clip, the drop penalty; the agent sees
the training env's observation (measured levels, commanded levels from ``infos["levels"]``, or
both). The transitions are then replayed backwards as in
:func:`~dexgrip.training.skills.seed_from_demonstrations`.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from dexgrip.training.datasets import DatasetError, open_dataset

__all__ = ["dataset_rollouts", "replay_backwards", "seed_from_dataset"]

Transition = tuple[Any, int, float, Any, bool]
SKILL_ENV_ID = "dexgrip/Skill-v0"
#: Actions after a return to the grasp levels before the grasp bonus is paid again.
GRASP_BONUS_GAP = 4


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


def _shaped(env: Any, episode: Any) -> np.ndarray:
    """The episode's rewards with the training env's shaping (module docstring)."""
    rewards = np.asarray(episode.rewards, dtype=np.float64).copy()
    infos = episode.infos
    levels = np.asarray(infos["levels"])[1:]
    terms = infos.get("reward_terms", {})
    bonus = float(env.get_wrapper_attr("grasp_bonus"))
    clip = env.get_wrapper_attr("progress_clip")
    penalty = float(env.get_wrapper_attr("drop_penalty"))
    if bonus:
        home = env.get_wrapper_attr("grasp_levels")()
        since = 0
        for t, term in enumerate(episode.terminations):
            if term:
                continue
            since += 1
            if since >= GRASP_BONUS_GAP and np.array_equal(levels[t], home):
                since = 0
                rewards[t] += bonus
    if clip is not None and "progress" in terms:
        raw = np.nan_to_num(np.asarray(terms["progress"], dtype=np.float64)[1:])
        rewards += np.clip(raw, -clip, clip) - raw
    if penalty:
        rewards += penalty * np.asarray(infos["dropped"], dtype=bool)[1:]
    return rewards


def dataset_rollouts(
    dataset: Any, env: Any, agent: Any, skill: str, episodes: int, source: str = "dataset"
) -> list[list[Transition]]:
    """The first ``episodes`` episodes of ``dataset`` as ``(s, a, r, s', terminated)`` lists,
    states through ``agent.indexer`` of the training env's observation, rewards shaped."""
    from dexgrip.training.skills import skill_observation

    _check_source(dataset, skill, source)
    observation = env.get_wrapper_attr("observation")
    rollouts = []
    for episode in dataset.iterate_episodes(dataset.episode_indices[:episodes]):
        obs = np.asarray(episode.observations)
        levels = np.asarray(episode.infos["levels"])
        states = [
            agent.indexer(skill_observation(obs[t], {"levels": levels[t]}, observation))
            for t in range(len(obs))
        ]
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
    agent: Any, rollouts: list[list[Transition]], *, sweeps: int, alpha: float
) -> None:
    """``sweeps`` one-step Q-learning passes of step ``alpha`` over ``rollouts``, each
    rollout backwards, into ``agent``'s table."""
    table = agent.table
    g = agent.gamma
    for _ in range(sweeps):
        for traj in rollouts:
            for s, a, r, s2, term in reversed(traj):
                row = table.row(s)
                q = float(table.values(row)[a])
                nxt = 0.0 if term else float(table.values(table.find(s2)).max())
                table.add_one(row, a, alpha * (r + g * nxt - q))


def seed_from_dataset(
    agent: Any,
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
