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

from dexgrip.cli._common import CliError
from dexgrip.cli.evaluate import load_policy
from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OptionSet, hand_coded_option
from dexgrip.training.hierarchical import orient_env_kwargs
from dexgrip.training.pipeline import load_run_config
from dexgrip.training.qualify import compare
from dexgrip.training.tasks import TaskResults, TaskSeries, run_series, task_pool


def series_of(run: Path, skill: str, nominal: bool, seed: int) -> dict[str, TaskSeries]:
    """The run's agent over its options and over them with ``skill``'s gait, as series."""
    try:
        options, agent, orient, _, _ = load_policy(run, None, None)
    except CliError as exc:
        raise SystemExit(f"gait_swapped.py: {exc}") from None
    cfg = load_run_config(run)
    options = options.with_termination(**cfg.option) if cfg.option else options
    k = SKILLS.index(skill)
    swapped = [
        hand_coded_option(skill, **cfg.option) if j == k else o for j, o in enumerate(options)
    ]
    world = orient_env_kwargs(orient)
    if not nominal:
        world = {**world, **cfg.randomized_world()}
    return {
        "run": TaskSeries(options, agent, seed, world),
        "gait": TaskSeries(OptionSet(swapped), agent, seed, world),
    }


def report(results: dict[str, TaskResults], skill: str, world: str) -> None:
    """Each series' summary, then qualification's comparison of the two (:func:`compare`)."""
    for name, r in results.items():
        s = r.episodes.summary()
        print(
            f"{name:5s} true success {s['true_success_rate']:.1%}, drops {s['drop_rate']:.3f} "
            f"per attempt, low-level median {s['median_low_level_actions']:g}"
        )
    a, b = results["run"], results["gait"]
    c = compare(a, b, skill, world)
    print(
        f"{skill}: {c.learned_drops} drops in {c.learned_runs} runs, the gait {c.hand_drops} in "
        f"{c.hand_runs}; p that the run's drops more per run: {c.p_more_drops:.3f}"
    )
    diff = a.episodes.low_level_actions - b.episodes.low_level_actions
    only_run = int((a.episodes.success & ~b.episodes.success).sum())
    only_gait = int((b.episodes.success & ~a.episodes.success).sum())
    print(
        f"paired low-level actions: {int((diff < 0).sum())} tasks fewer, "
        f"{int((diff > 0).sum())} more (p fewer {c.p_fewer_actions:.3f}, p more "
        f"{c.p_more_actions:.3f}); solved by one only: the run {only_run}, the gait {only_gait}"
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
    series = series_of(args.run, args.skill, args.nominal, args.seed)
    with task_pool(args.workers) as pool:
        results = {
            name: run_series(s, 0, args.episodes, pool=pool, workers=args.workers)
            for name, s in series.items()
        }
    report(results, args.skill, "nominal" if args.nominal else "randomized")


if __name__ == "__main__":
    main()
