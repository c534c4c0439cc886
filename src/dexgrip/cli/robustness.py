"""``dexgrip robustness``: skills and the task on grippers that are not the nominal model."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip._atomic import atomic_write_csv, atomic_write_text
from dexgrip.cli._common import CliError, add_output_flags, echo, nonneg_int, positive_int

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip robustness                          # the hand-coded gaits
  dexgrip robustness runs/x --out rob/x       # a run's frozen options (RUN/options)
  dexgrip robustness --task-episodes 100 --sensors ideal
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robustness",
        help="each skill and the task under one-at-a-time perturbations and full randomisation",
        description="Run every skill and the orientation task (hand-coded high level) on the "
        "nominal gripper, on each range of dexgrip.backends.PhysicsRanges set to its low and "
        "high end, and on fully randomised grippers; write robustness.csv, robustness.md and "
        "robustness.png.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "source",
        nargs="?",
        type=Path,
        default=None,
        help="a run folder or an options folder (default: the hand-coded gaits)",
    )
    add_output_flags(p, out_help="report folder (default robustness/)")
    p.add_argument("--sensors", choices=("ideal", "realistic"), default="realistic")
    p.add_argument("--skill-episodes", type=positive_int, default=10, help="per skill and range")
    p.add_argument("--task-episodes", type=nonneg_int, default=50, help="per range (0: no task)")
    p.add_argument("--seed", type=nonneg_int, default=0)
    p.add_argument(
        "--randomized-only", action="store_true", help="nominal and full randomisation only"
    )
    p.set_defaults(func=cmd_robustness)


def _options(source: Path | None):
    from dexgrip.hierarchy import OptionSet

    if source is None:
        return OptionSet.hand_coded()
    folder = source / "options" if (source / "options" / "manifest.json").is_file() else source
    if not (folder / "manifest.json").is_file():
        raise CliError(
            f"{source} is neither a run folder (with options/) nor an options folder "
            "(with manifest.json); give one, or no argument for the hand-coded gaits"
        )
    return OptionSet.load(folder)


def cmd_robustness(args: argparse.Namespace) -> int:
    """``dexgrip robustness``."""
    from tqdm.auto import tqdm

    from dexgrip.training.robustness import (
        ROBUSTNESS_COLUMNS,
        conditions,
        markdown_table,
        robustness_rows,
    )

    options = _options(args.source)
    out = args.out or Path("robustness")
    if out.exists() and any(out.iterdir()) and not args.force:
        raise CliError(f"{out} is not empty; choose another --out or pass --force")
    n = len(conditions(one_at_a_time=not args.randomized_only))
    bar = tqdm(total=n * (8 + (args.task_episodes > 0)), unit="run", disable=args.quiet)

    def progress(what: str) -> None:
        bar.set_description(what)
        bar.update(1)

    try:
        rows = robustness_rows(
            options,
            sensors=args.sensors,
            skill_episodes=args.skill_episodes,
            task_episodes=args.task_episodes,
            task=args.task_episodes > 0,
            seed=args.seed,
            one_at_a_time=not args.randomized_only,
            progress=progress,
        )
    finally:
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_csv(
        out / "robustness.csv",
        ROBUSTNESS_COLUMNS,
        ([r[c] for c in ROBUSTNESS_COLUMNS] for r in rows),
    )
    table = markdown_table(rows)
    atomic_write_text(out / "robustness.md", table)
    try:
        from dexgrip.training.robustness_plot import plot_robustness

        plot_robustness(rows, out / "robustness.png")
    except ImportError:
        echo('dexgrip: no plot (matplotlib is missing: pip install "dexgrip[plot]")')
    echo(table)
    echo(f"report: {out}")
    return 0
