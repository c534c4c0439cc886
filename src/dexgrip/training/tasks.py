"""High-level tasks seeded one by one, so that a series can run in worker processes.

Task ``k`` of a series with seed ``s`` (:class:`TaskSeries`) starts from
``env.reset(seed=...)`` with a seed drawn from ``SeedSequence([s, k])``, and before it the
generators of its policies (the high level's and each option policy's tie-breaks) are
reseeded from the same sequence. A task's result therefore depends on the options, the
policy, ``s`` and ``k`` only: a series cut into chunks and run in any number of processes
(:func:`run_series`) gives the same rows, in order, as one process.

Every task's low-level actions and drop are charged to the option that was running
(:class:`OptionLedger`), for the judging of learned options
(:mod:`dexgrip.training.qualify`).
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import numbers
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip._atomic import jsonable
from dexgrip.constants import SKILLS
from dexgrip.hierarchy.options import OptionSet
from dexgrip.training.hierarchical import OrientEpisodes, evaluate_orient
from dexgrip.training.workers import worker_pool

__all__ = [
    "OptionLedger",
    "TaskResults",
    "TaskSeries",
    "chunk_size",
    "run_listed",
    "run_series",
    "run_tasks",
    "run_tasks_at",
    "task_pool",
    "task_seed",
]

#: Most tasks per chunk handed to a worker (a chunk builds its own env).
MAX_CHUNK = 25


class OptionLedger(gym.Wrapper):
    """Charges each high-level step's low-level actions and drop to the option that ran.

    ``runs``, ``drops`` and ``actions`` hold one row per episode (from ``reset``) and one
    column per option in paper order; an option that was chosen but could not start (it held
    still one control period) is not charged.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.runs: list[np.ndarray] = []
        self.drops: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> Any:
        for rows in (self.runs, self.drops, self.actions):
            rows.append(np.zeros(len(SKILLS), dtype=np.int64))
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        a = int(action)
        started = bool(self.env.unwrapped.action_mask()[a])  # type: ignore[attr-defined]
        obs, reward, terminated, truncated, info = self.env.step(action)
        if started:
            self.runs[-1][a] += 1
            self.drops[-1][a] += int(bool(info["dropped"]))
            self.actions[-1][a] += int(info["duration"])
        return obs, reward, terminated, truncated, info


@dataclass(frozen=True)
class TaskSeries:
    """Tasks of ``dexgrip/Orient-v0`` over ``options`` (built with ``env_kwargs``), chosen
    by ``policy`` (anything with ``act(obs, greedy=True, action_mask=...)``), seeded from
    ``seed`` task by task. Workers get a copy (pickled through the pool)."""

    options: OptionSet
    policy: Any
    seed: int
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValueError(f"seed={self.seed!r} must be an integer >= 0")


@dataclass(frozen=True)
class TaskResults:
    """Tasks' episodes, per-task per-option charges (``(tasks, 8)`` arrays: runs, drops,
    low-level actions) and each task's drawn gripper (JSON; ``None`` on the nominal one)."""

    episodes: OrientEpisodes
    runs: np.ndarray
    drops: np.ndarray
    actions: np.ndarray
    physics: tuple[str | None, ...] = ()

    def __len__(self) -> int:
        return len(self.episodes)

    def head(self, tasks: int) -> TaskResults:
        """The first ``tasks`` tasks (a series that stopped there)."""
        if tasks > len(self):
            raise ValueError(f"the results hold {len(self)} tasks, not {tasks}")
        return TaskResults(
            OrientEpisodes.from_rows(self.episodes.rows()[:tasks]),
            self.runs[:tasks],
            self.drops[:tasks],
            self.actions[:tasks],
            self.physics[:tasks],
        )

    def take(self, indices: Iterable[int]) -> TaskResults:
        """The tasks at ``indices`` (positions in these results), in that order."""
        rows = self.episodes.rows()
        picks = np.fromiter(indices, dtype=np.int64)
        return TaskResults(
            OrientEpisodes.from_rows([rows[k] for k in picks]),
            self.runs[picks],
            self.drops[picks],
            self.actions[picks],
            tuple(self.physics[k] for k in picks) if self.physics else (),
        )

    @classmethod
    def joined(cls, parts: list[TaskResults]) -> TaskResults:
        """The parts one after another."""
        rows = [r for p in parts for r in p.episodes.rows()]
        runs, drops, actions = (
            _charges([getattr(p, name) for p in parts]) for name in ("runs", "drops", "actions")
        )
        physics = tuple(x for p in parts for x in p.physics)
        return cls(OrientEpisodes.from_rows(rows), runs, drops, actions, physics)


def _charges(rows: list[Any]) -> np.ndarray:
    """Per-task, per-option counts stacked into one ``(tasks, 8)`` array."""
    if not rows:
        return np.zeros((0, len(SKILLS)), dtype=np.int64)
    return np.concatenate([np.asarray(r, dtype=np.int64) for r in rows]).reshape(-1, len(SKILLS))


def task_seed(seed: int, task: int) -> np.random.SeedSequence:
    """The seed sequence of task ``task`` of a series seeded with ``seed``."""
    return np.random.SeedSequence([seed, task])


def _has_rng(policy: Any) -> bool:
    return isinstance(getattr(policy, "rng", None), np.random.Generator)


def _reseed(policy: Any, options: OptionSet, sequence: np.random.SeedSequence) -> int:
    """Reseed the generators of ``policy`` and of the option policies from ``sequence``;
    returns the env's reset seed."""
    reset, high, *per_option = sequence.spawn(2 + len(options))
    if _has_rng(policy):
        policy.rng = np.random.default_rng(high)
    for option, child in zip(options, per_option, strict=True):
        owner: Any = option.policy
        if _has_rng(owner):
            owner.rng = np.random.default_rng(child)
    return int(reset.generate_state(1)[0])


def run_tasks(series: TaskSeries, first: int, count: int) -> TaskResults:
    """Tasks ``first`` to ``first + count - 1`` of ``series`` in this process (on a copy:
    the series' policies and options are not changed)."""
    if first < 0 or count < 0:
        raise ValueError(f"first={first} and count={count} must be >= 0")
    return run_tasks_at(series, range(first, first + count))


def run_tasks_at(series: TaskSeries, tasks: Sequence[int]) -> TaskResults:
    """The tasks numbered ``tasks`` of ``series``, in that order, in this process (on a copy:
    the series' policies and options are not changed)."""
    if any(k < 0 for k in tasks):
        raise ValueError(f"task numbers must be >= 0, got {min(tasks)}")
    series = copy.deepcopy(series)
    env = OptionLedger(
        gym.make("dexgrip/Orient-v0", options=series.options, **dict(series.env_kwargs))
    )
    parts, physics = [], []
    try:
        options = env.unwrapped.option_set  # type: ignore[attr-defined]
        for k in tasks:
            reset_seed = _reseed(series.policy, options, task_seed(series.seed, k))
            parts.append(evaluate_orient(env, series.policy, 1, seed=reset_seed))
            drawn = env.unwrapped.physics  # type: ignore[attr-defined]
            physics.append(None if drawn is None else json.dumps(jsonable(drawn)))
    finally:
        env.close()
    rows = [r for p in parts for r in p.rows()]
    runs, drops, actions = (_charges(c) for c in (env.runs, env.drops, env.actions))
    return TaskResults(OrientEpisodes.from_rows(rows), runs, drops, actions, tuple(physics))


@contextlib.contextmanager
def task_pool(workers: int) -> Iterator[Executor | None]:
    """A pool of ``workers`` processes that die with this one (:func:`worker_pool`), or
    ``None`` for one worker (tasks then run in this process)."""
    if workers < 1:
        raise ValueError(f"workers={workers} must be >= 1")
    if workers == 1:
        yield None
        return
    pool = worker_pool(workers)
    try:
        yield pool
    except BaseException:  # the tasks write nothing: drop the queued ones, do not wait
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def chunk_size(count: int, workers: int) -> int:
    """Tasks per chunk: about four chunks per worker, at most :data:`MAX_CHUNK`."""
    return max(1, min(MAX_CHUNK, math.ceil(count / (4 * max(workers, 1)))))


def run_series(
    series: TaskSeries,
    first: int,
    count: int,
    *,
    pool: Executor | None = None,
    workers: int = 1,
    chunk: int | None = None,
    on_chunk: Callable[[TaskResults], None] | None = None,
) -> TaskResults:
    """Tasks ``first`` to ``first + count - 1`` of ``series``, in chunks of ``chunk`` tasks
    (default :func:`chunk_size` for ``workers``) run in ``pool`` (in this process without
    one); ``on_chunk`` gets each chunk's results in order as soon as all before it are in.
    The results are the same whatever the pool, the workers and the chunks."""
    if count < 0 or first < 0:
        raise ValueError(f"first={first} and count={count} must be >= 0")
    size = chunk_size(count, workers) if chunk is None else chunk
    if size < 1:
        raise ValueError(f"chunk={chunk} must be >= 1")
    groups = [range(k, min(k + size, first + count)) for k in range(first, first + count, size)]
    return _run_groups(series, groups, pool, on_chunk)


def run_listed(
    series: TaskSeries,
    tasks: Iterable[int],
    *,
    pool: Executor | None = None,
    workers: int = 1,
) -> TaskResults:
    """The tasks numbered ``tasks`` of ``series``, in that order, in chunks of
    :func:`chunk_size` run in ``pool``: each the same task as in :func:`run_series`."""
    listed = [int(k) for k in tasks]
    size = chunk_size(len(listed), workers)
    groups = [listed[j : j + size] for j in range(0, len(listed), size)]
    return _run_groups(series, groups, pool, None)


def _run_groups(
    series: TaskSeries,
    groups: Sequence[Sequence[int]],
    pool: Executor | None,
    on_chunk: Callable[[TaskResults], None] | None,
) -> TaskResults:
    parts = []
    with contextlib.closing(_chunks(series, groups, pool)) as chunks:
        for part in chunks:
            parts.append(part)
            if on_chunk is not None:
                on_chunk(part)
    return TaskResults.joined(parts)


def _chunks(
    series: TaskSeries, groups: Sequence[Sequence[int]], pool: Executor | None
) -> Generator[TaskResults, None, None]:
    if pool is None or len(groups) == 1:  # one chunk: no process to start
        for group in groups:
            yield run_tasks_at(series, group)
        return
    futures = [pool.submit(run_tasks_at, series, group) for group in groups]
    try:
        for future in futures:
            yield future.result()
    finally:
        for future in futures:
            future.cancel()
