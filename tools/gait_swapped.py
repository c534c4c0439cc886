"""A run's high level over its options against the same high level with one option's gait
swapped in, on the same tasks, with every drop charged to the option that was running.

    python tools/gait_swapped.py RUN [--skill lift] [--episodes 1000] [--seed 30000]
        [--nominal] [--workers 2]

Both series start task ``k`` from the same orientation and, unless ``--nominal``, on the same
drawn gripper (the run's ``[randomize]`` ranges and sensors). Prints per series: true
success, drops per attempt, median low-level actions, the skill's runs and drops; then the
one-sided p-value of more drops per run (the test of qualification), the paired sign test of
low-level actions and the tasks only one of the two solved.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

from dexgrip.agents import load_agent
from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OptionSet, hand_coded_option
from dexgrip.training.hierarchical import orient_env_kwargs
from dexgrip.training.pipeline import load_run_config
from dexgrip.training.qualify import p_greater, p_more_drops
from dexgrip.training.tasks import TaskResults, TaskSeries, run_series, task_pool


def series_of(run: Path, skill: str, nominal: bool, seed: int) -> dict[str, TaskSeries]:
    """The run's agent over its options and over them with ``skill``'s gait, as series."""
    cfg = load_run_config(run)
    options = OptionSet.load(run / "options")
    options = options.with_termination(**cfg.option) if cfg.option else options
    env = gym.make("dexgrip/Orient-v0", options=options)
    agent = load_agent(
        run / "orient_agent.npz",
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    env.close()
    k = SKILLS.index(skill)
    swapped = [
        hand_coded_option(skill, **cfg.option) if j == k else o for j, o in enumerate(options)
    ]
    world = orient_env_kwargs(cfg.orient)
    if not nominal:
        world = {**world, **cfg.randomized_world()}
    return {
        "run": TaskSeries(options, agent, seed, world),
        "gait": TaskSeries(OptionSet(swapped), agent, seed, world),
    }


def report(results: dict[str, TaskResults], skill: str) -> None:
    k = SKILLS.index(skill)
    for name, r in results.items():
        s = r.episodes.summary()
        print(
            f"{name:5s} true success {s['true_success_rate']:.1%}, drops {s['drop_rate']:.3f} "
            f"per attempt, low-level median {s['median_low_level_actions']:g}; {skill}: "
            f"{int(r.drops[:, k].sum())} drops in {int(r.runs[:, k].sum())} runs"
        )
    a, b = results["run"], results["gait"]
    p = p_more_drops(
        int(a.drops[:, k].sum()), int(a.runs[:, k].sum()),
        int(b.drops[:, k].sum()), int(b.runs[:, k].sum()),
    )  # fmt: skip
    diff = a.episodes.low_level_actions - b.episodes.low_level_actions
    fewer, more = int((diff < 0).sum()), int((diff > 0).sum())
    only_run = int((a.episodes.success & ~b.episodes.success).sum())
    only_gait = int((b.episodes.success & ~a.episodes.success).sum())
    print(f"p that the run's {skill} drops more per run: {p:.3f}")
    print(
        f"paired low-level actions: {fewer} tasks fewer, {more} more (p fewer "
        f"{p_greater(fewer, more):.3f}, p more {p_greater(more, fewer):.3f}); solved by one "
        f"only: the run {only_run}, the gait {only_gait}"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--skill", default="lift", choices=SKILLS)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=30000, help="seed of the tasks")
    p.add_argument("--nominal", action="store_true", help="the model, ideal sensors")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    if args.episodes < 1 or args.workers < 1 or args.seed < 0:
        p.error("--episodes and --workers must be >= 1, --seed >= 0")
    if not (args.run / "orient_agent.npz").is_file():
        p.error(f"{args.run}: no orient_agent.npz; give a finished run folder")
    series = series_of(args.run, args.skill, args.nominal, args.seed)
    with task_pool(args.workers) as pool:
        results = {
            name: run_series(s, 0, args.episodes, pool=pool, workers=args.workers)
            for name, s in series.items()
        }
    report(results, args.skill)


if __name__ == "__main__":
    main()
