"""A learned option's qualification trial run alone against one that takes tasks from its base.

    python benchmarks/bench_shared_trials.py [--skill rotate_right] [--tasks 120] [--repeats 3]
        [--workers 2] [--randomized]

The candidate is the skill's gait saved as a learned option (the same policy, so both trials
must give the same rows). The base trial (all gaits) runs once; then, alternately, the
candidate's trial runs every task (``TrialRun`` without a base) and runs only the tasks in
which the base ran the skill (``TrialRun(base=..., differs_at=...)``). Prints each run's wall
seconds, the medians, their ratio, the share of tasks run and the load average; checks that
both give the same rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OptionSet
from dexgrip.training.config import PipelineConfig
from dexgrip.training.qualify import Trial, TrialRun
from dexgrip.training.tasks import task_pool


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--skill", default="rotate_right", choices=SKILLS)
    p.add_argument("--tasks", type=int, default=120)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=7919)
    p.add_argument("--randomized", action="store_true", help="drawn grippers, realistic sensors")
    args = p.parse_args()
    if args.tasks < 1 or args.workers < 1 or args.repeats < 1:
        p.error("--tasks, --workers and --repeats must be >= 1")
    cfg = PipelineConfig()
    world = {**cfg.orient.margins(), **(cfg.randomized_world() if args.randomized else {})}
    gaits = OptionSet.hand_coded()
    k = SKILLS.index(args.skill)
    candidate = OptionSet(
        [dataclasses.replace(o, source="agent") if j == k else o for j, o in enumerate(gaits)]
    )
    times: dict[str, list[float]] = {"alone": [], "shared": []}
    with task_pool(args.workers) as pool:
        kwargs = {"seed": args.seed, "env_kwargs": world, "pool": pool, "workers": args.workers}
        base = TrialRun(gaits, **kwargs)
        base.extend(args.tasks)
        reference: Trial | None = None
        for r in range(args.repeats):
            for mode in times:
                shared = {"base": base, "differs_at": k} if mode == "shared" else {}
                t0 = time.perf_counter()
                trial = TrialRun(candidate, **kwargs, **shared).extend(args.tasks)
                times[mode].append(time.perf_counter() - t0)
                reference = trial if reference is None else reference
                assert trial.episodes.rows() == reference.episodes.rows()
                assert np.array_equal(trial.actions, reference.actions)
                print(f"repeat {r}: {mode:6s} {times[mode][-1]:7.1f} s", flush=True)
    ran = float(np.mean(base.trial().runs[:, k] > 0))
    alone, shared_s = (statistics.median(times[m]) for m in times)
    where = "drawn grippers" if args.randomized else "the model"
    print(f"{args.skill}, {args.tasks} tasks on {where}, median of {args.repeats}: ", end="")
    print(f"alone {alone:.1f} s, shared {shared_s:.1f} s, ratio {shared_s / alone:.2f} ", end="")
    print(f"({ran:.0%} of the tasks run; same rows)")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
