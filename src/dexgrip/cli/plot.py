"""``dexgrip plot``: learning curves in the style of the paper's Figs. 5-7 from run folders."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip.cli._common import CliError, echo, positive_int
from dexgrip.constants import SKILLS

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip plot runs/a                       # into runs/a/plots
  dexgrip plot runs/a runs/b --out cmp      # overlay two runs
  dexgrip plot runs/sweep-*/trial-*         # sweep trials (skill or high-level curves)
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="learning curves (Figs. 5-7 style) from run folders",
        description="skills.png: reward per step averaged over blocks of --block episodes "
        "(Fig. 5/6 style), one line per skill and run; fig7.png: high-level actions per "
        "learning episode (Fig. 7 style), one line per run. Reads the CSVs of run folders, "
        "train-skill folders and sweep trials.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("runs", nargs="+", type=Path, help="run folders")
    p.add_argument("--out", type=Path, default=None, help="folder (default: RUN/plots)")
    p.add_argument("--block", type=positive_int, default=25, help="episodes per point (25)")
    p.set_defaults(func=cmd_plot)


def _skill_csvs(run: Path) -> dict[str, Path]:

    found = {}
    for folder in (run / "skills", run):
        for s in SKILLS:
            if (folder / f"{s}.csv").is_file() and s not in found:
                found[s] = folder / f"{s}.csv"
    if (run / "curve.csv").is_file():
        found["curve"] = run / "curve.csv"
    return found


def cmd_plot(args: argparse.Namespace) -> int:
    """Write the PNGs."""
    from dexgrip.training.run_folder import plot_high_level, plot_skill_curves, read_csv

    for r in args.runs:
        if not r.is_dir():
            raise CliError(f"run folder {r} not found")
    multi = len(args.runs) > 1
    skills, orient = {}, {}
    for r in args.runs:
        for s, path in _skill_csvs(r).items():
            skills[f"{r.name}: {s}" if multi else s] = read_csv(path)
        train = r / "curves" / "orient_train.csv"
        if train.is_file():
            orient[r.name if multi else ""] = read_csv(train)
    if not skills and not orient:
        raise CliError(
            f"no curves in {', '.join(map(str, args.runs))}; give folders written by "
            "dexgrip run, train-skill or sweep"
        )
    out = args.out or (args.runs[0] / "plots")
    try:
        written = []
        if skills:
            written.append(plot_skill_curves(skills, out / "skills.png", block=args.block))
        if orient:
            written.append(plot_high_level(orient, out / "fig7.png"))
    except ImportError as exc:
        raise CliError(str(exc)) from None
    for w in written:
        echo(str(w))
    return 0
