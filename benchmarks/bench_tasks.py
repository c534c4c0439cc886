"""High-level tasks in one process against a pool of worker processes, side by side.

    python benchmarks/bench_tasks.py [--tasks 200] [--workers 2] [--repeats 3]

Runs the same series (the eight gaits, the hand-coded high level with 30% random options, as
qualification's trials choose) ``--repeats`` times in one process and in ``--workers``
spawned processes, alternately, and prints each run's wall seconds, the medians, their
ratio and the load average. Checks that both give the same rows.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from dexgrip.hierarchy import OptionSet
from dexgrip.hierarchy.rule import ExploringRulePolicy
from dexgrip.training.tasks import TaskResults, TaskSeries, run_series, task_pool


def timed(series: TaskSeries, tasks: int, workers: int) -> tuple[float, TaskResults]:
    """(wall s, results) of ``tasks`` tasks in ``workers`` processes (pool start included)."""
    t0 = time.perf_counter()
    with task_pool(workers) as pool:
        results = run_series(series, 0, tasks, pool=pool, workers=workers)
    return time.perf_counter() - t0, results


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--tasks", type=int, default=200)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=7919)
    args = p.parse_args()
    if args.workers < 2:
        p.error(f"--workers {args.workers}: compare one process with at least 2")
    series = TaskSeries(OptionSet.hand_coded(), ExploringRulePolicy(0.3, args.seed), args.seed)
    times: dict[int, list[float]] = {1: [], args.workers: []}
    reference: TaskResults | None = None
    for r in range(args.repeats):
        for workers in times:
            seconds, results = timed(series, args.tasks, workers)
            times[workers].append(seconds)
            if reference is None:
                reference = results
            assert results.episodes.rows() == reference.episodes.rows()
            assert np.array_equal(results.actions, reference.actions)
            print(f"repeat {r}: {workers} process(es) {seconds:7.1f} s", flush=True)
    one, many = (statistics.median(times[w]) for w in times)
    print(f"{args.tasks} tasks, median of {args.repeats}: 1 process {one:.1f} s, ", end="")
    print(f"{args.workers} processes {many:.1f} s, speed-up {one / many:.2f}x (same rows)")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
