"""Learning curves of several agents over several seeds and two starts, run in worker processes.

Figs. 5 and 6 train every agent once per seed and per *variant*: ``"scratch"`` (an empty
table, the paper's setting) and ``"warm"`` (warm-started from the hand-coded gait before the
first online episode). A job is one (agent, variant, seed); its result depends only on its
arguments, never on the number of workers or the order in which they finish. This module
holds what both figures share: the seed list of the command line, the pool of jobs, the
long-format CSV (one row per agent, variant, seed and block of episodes) and its reading.
"""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from dexgrip._atomic import atomic_write_csv
from dexgrip.training.loop import reward_per_step_blocks
from dexgrip.training.workers import worker_pool

__all__ = [
    "CURVE_COLUMNS",
    "VARIANTS",
    "VARIANT_TITLES",
    "Curves",
    "curve_rows",
    "parse_seeds",
    "parse_variants",
    "read_curves",
    "run_jobs",
    "seeded_curve_rows",
    "write_curves",
]

VARIANTS: tuple[str, ...] = ("scratch", "warm")
VARIANT_TITLES: dict[str, str] = {
    "scratch": "from scratch (the paper's setting)",
    "warm": "warm-started from the hand-coded gait",
}
#: Columns every curve CSV ends with (the agent's own columns come first).
CURVE_COLUMNS: tuple[str, ...] = (
    "variant",
    "seed",
    "block",
    "episode",
    "reward_per_step",
    "steps_per_episode",
    "wall_seconds",
)
_SEEDS_HINT = "give seeds >= 0 as a range 0-4, a list 0,1,2, or both (0-2,7)"


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> ``(0, 1, 2, 3, 4)``; ``"0,1,2"`` -> ``(0, 1, 2)``; parts can be mixed.

    A bad value is a ``ValueError`` of one line that names it and the fix.
    """
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if m is None:
            raise ValueError(f"--seeds {text!r}: {part!r} is not a seed; {_SEEDS_HINT}")
        first = int(m.group(1))
        last = first if m.group(2) is None else int(m.group(2))
        if last < first:
            raise ValueError(f"--seeds {text!r}: a range runs upwards, e.g. {last}-{first}")
        seeds.extend(range(first, last + 1))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r} names a seed twice; {_SEEDS_HINT}")
    return tuple(seeds)


def parse_variants(text: str) -> tuple[str, ...]:
    """``"both"`` -> :data:`VARIANTS`; else one variant name (``scratch`` or ``warm``)."""
    if text == "both":
        return VARIANTS
    if text not in VARIANTS:
        raise ValueError(f"--variant {text!r}: choose scratch, warm or both")
    return (text,)


def run_jobs(
    fn: Callable[..., dict[str, Any]],
    jobs: Sequence[tuple[Any, ...]],
    *,
    workers: int,
    label: str = "",
    progress: bool = False,
    cost: Callable[[tuple[Any, ...]], float] | None = None,
) -> list[dict[str, Any]]:
    """``fn(*job)`` for every job, in ``workers`` processes that die with this one
    (:func:`dexgrip.training.workers.worker_pool`; ``workers=1``: in this process).

    Results in the order of ``jobs``, whatever the order in which they finish. ``cost``: a
    guess of a job's run time; the costliest are started first (less idle time at the end).
    ``progress``: a progress bar (tqdm, on stderr) of finished jobs.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    order = sorted(range(len(jobs)), key=lambda k: -cost(jobs[k]) if cost else 0.0)
    results: dict[int, dict[str, Any]] = {}
    with tqdm(total=len(jobs), desc=label, unit="run", disable=not progress) as bar:
        if workers == 1 or len(jobs) == 1:
            for k in order:
                results[k] = fn(*jobs[k])
                bar.update()
        else:
            with worker_pool(min(workers, len(jobs))) as pool:
                futures = {pool.submit(fn, *jobs[k]): k for k in order}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update()
    return [results[k] for k in range(len(jobs))]


def seeded_curve_rows(
    fn: Callable[..., dict[str, Any]],
    specs: Sequence[Any],
    variants: Sequence[str],
    seeds: Sequence[int],
    job_args: tuple[Any, ...],
    block: int,
    *,
    workers: int,
    label: str,
    progress: bool,
    cost: Callable[[tuple[Any, ...]], float] | None = None,
) -> list[dict[str, Any]]:
    """CSV rows of every ``fn(spec, variant, seed, *job_args)`` (each agent spec, variant and
    seed one job of :func:`run_jobs`), in that order."""
    jobs: list[tuple[Any, ...]] = [
        (spec, variant, int(seed), *job_args)
        for variant in variants
        for spec in specs
        for seed in seeds
    ]
    results = run_jobs(fn, jobs, workers=workers, label=label, progress=progress, cost=cost)
    rows = []
    for (spec, variant, seed, *_), res in zip(jobs, results, strict=True):
        rows += curve_rows(spec.columns(), variant, seed, res, block)
    return rows


def curve_rows(
    agent_columns: Mapping[str, Any], variant: str, seed: int, result: Mapping[str, Any], block: int
) -> list[dict[str, Any]]:
    """CSV rows of one job: reward per step and mean episode length per block of episodes."""
    curve = reward_per_step_blocks(result["returns"], result["lengths"], block)
    lengths = np.asarray(result["lengths"], dtype=np.float64)[: curve.size * block]
    steps = lengths.reshape(curve.size, block).mean(axis=1)
    return [
        {
            **agent_columns,
            "variant": variant,
            "seed": int(seed),
            "block": k,
            "episode": (k + 1) * block,
            "reward_per_step": float(curve[k]),
            "steps_per_episode": float(steps[k]),
            "wall_seconds": float(result["wall_seconds"]),
        }
        for k in range(curve.size)
    ]


def write_curves(
    path: str | os.PathLike[str], columns: Sequence[str], rows: Sequence[Mapping[str, Any]]
) -> Path:
    """The long-format CSV of ``rows`` (every seed's curve), written atomically."""
    return atomic_write_csv(path, tuple(columns), ([row[c] for c in columns] for row in rows))


@dataclass(frozen=True)
class Curves:
    """Every seed's curve of one agent in one variant, as read back from a curve CSV."""

    label: str
    algorithm: str
    variant: str
    seeds: tuple[int, ...]
    episodes: np.ndarray
    """Episode at the end of each block (1-D, int)."""
    reward_per_step: np.ndarray
    """Seeds x blocks."""
    steps_per_episode: np.ndarray
    """Seeds x blocks."""
    wall_seconds: np.ndarray
    """Per seed: wall time of the job, s."""


def read_curves(csv_path: str | os.PathLike[str]) -> list[Curves]:
    """The curves of a Fig. 5/6 CSV, one :class:`Curves` per (variant, label), file order."""
    groups: dict[tuple[str, str], dict[int, list[dict[str, str]]]] = {}
    with open(csv_path, newline="") as fh:
        for row in csv.DictReader(fh):
            key = (row["variant"], row["label"])
            groups.setdefault(key, {}).setdefault(int(row["seed"]), []).append(row)
    out = []
    for (variant, label), by_seed in groups.items():
        seeds = tuple(sorted(by_seed))
        rows = [sorted(by_seed[s], key=lambda r: int(r["block"])) for s in seeds]
        n = {len(r) for r in rows}
        if len(n) != 1:
            raise ValueError(f"{csv_path}: {label!r} ({variant}) has seeds of unequal length {n}")
        out.append(
            Curves(
                label=label,
                algorithm=rows[0][0]["algorithm"],
                variant=variant,
                seeds=seeds,
                episodes=np.array([int(r["episode"]) for r in rows[0]]),
                reward_per_step=np.array([[float(r["reward_per_step"]) for r in s] for s in rows]),
                steps_per_episode=np.array(
                    [[float(r["steps_per_episode"]) for r in s] for s in rows]
                ),
                wall_seconds=np.array([float(s[0]["wall_seconds"]) for s in rows]),
            )
        )
    return out
