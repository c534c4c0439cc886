"""``dexgrip reproduce fig5|fig6|fig7|timing``: the paper's figures and learning-time table."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip.cli._common import CliError, echo, positive_int, seed_int

EPILOG = """examples:
  dexgrip reproduce fig5 --seeds 0-4               # tabular agents on rotate_right, 5 seeds
  dexgrip reproduce fig6 --variant scratch         # continuous agents, from scratch only
  dexgrip reproduce fig5 --quick                   # a first look (2 agents, 2 seeds)
  dexgrip reproduce fig7 --options runs/x/options  # high-level actions per episode, 5 seeds
  dexgrip reproduce timing --run runs/x            # learning-time table of a finished run
  dexgrip reproduce timing --quick                 # runs a quick main job first
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce Fig. 5, 6, 7 or the learning-time table",
        description="fig5: tabular agents with different parameters on rotate_right, reward per "
        "step every 25 episodes, mean and 95% band over seeds, from scratch and warm-started "
        "from the hand-coded gait (CSV + PNG + Markdown table); fig6: the same for the "
        "continuous agents; fig7: high-level "
        "actions per learning episode (CSV + PNG); timing: wall time per skill and for the "
        "high level beside the paper's 9 h / 1 h and simulated gripper time.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("figure", choices=("fig5", "fig6", "fig7", "timing"), help="what to make")
    p.add_argument("--out", type=Path, default=None, help="folder (default runs/FIGURE)")
    p.add_argument("--quick", action="store_true", help="a small budget (for a first look)")
    p.add_argument("--episodes", type=positive_int, default=None, help="learning episodes")
    p.add_argument("--seed", type=seed_int, default=None, help="timing: seed (0)")
    p.add_argument(
        "--seeds", type=seed_list, default=(0, 1, 2, 3, 4), help="fig5-7: e.g. 0-4 or 0,1,2"
    )
    p.add_argument(
        "--variant",
        choices=("scratch", "warm", "both"),
        default="both",
        help="fig5, fig6: from scratch, warm-started from the gait, or both (default)",
    )
    p.add_argument("--options", type=Path, default=None, help="fig7: options folder")
    p.add_argument("--run", type=Path, default=None, help="timing: a finished run folder")
    p.add_argument("--workers", type=positive_int, default=2, help="processes (2)")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce)


# The experiments are imported when a command runs, not with the parser (they import the
# training modules, about 0.4 s that every --help would pay; see cli/run.py).
def seed_list(value: str) -> tuple[int, ...]:
    """argparse type: seeds as a range ``0-4``, a list ``0,1,2`` or both."""
    from dexgrip.experiments.seeded import parse_seeds

    try:
        return parse_seeds(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--seeds ")) from None


def _check_out(out: Path, force: bool) -> None:
    if out.is_dir() and any(out.iterdir()) and not force:
        raise CliError(f"{out} is not empty; use --force to overwrite it or another --out")


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Dispatch to :mod:`dexgrip.experiments`."""
    out = args.out or Path("runs") / args.figure
    if args.seed is not None and args.figure != "timing":
        raise CliError(f"--seed is for timing; {args.figure} takes --seeds, e.g. --seeds 0-4")
    if args.figure in ("fig5", "fig6"):
        _check_out(out, args.force)
        paths = _run_band_figure(args, out)
    elif args.figure == "fig7":
        from dexgrip.experiments.fig7 import run_fig7

        if args.options is not None and not (args.options / "manifest.json").is_file():
            raise CliError(f"{args.options} is not an options folder (no manifest.json)")
        paths = run_fig7(
            out,
            episodes=args.episodes or 50,
            seeds=list(args.seeds),
            options=args.options,
            quick=args.quick,
            workers=args.workers,
            force=args.force,
        )
        if args.options is None:
            echo("fig7 used the hand-coded gaits; give --options RUN/options for learned skills")
    else:
        from dexgrip.experiments.timing import run_timing

        if args.run is not None and not (args.run / "summary.json").is_file():
            raise CliError(f"{args.run} has no summary.json; give a finished run folder")
        paths = run_timing(
            out,
            run=args.run,
            quick=args.quick,
            seed=args.seed or 0,
            workers=args.workers,
            force=args.force,
            quiet=args.quiet,
        )
        echo(Path(paths["md"]).read_text(encoding="utf-8"))
    for name, path in dict(paths).items():
        echo(f"{name}: {path}")
    return 0


def _run_band_figure(args: argparse.Namespace, out: Path) -> dict[str, Path]:
    """Fig. 5 or 6 over ``--seeds`` and ``--variant``, at the module's default budget."""
    from dexgrip.experiments import fig5, fig6
    from dexgrip.experiments.seeded import parse_variants

    module = fig5 if args.figure == "fig5" else fig6
    run = fig5.run_fig5 if args.figure == "fig5" else fig6.run_fig6
    episodes = args.episodes or (12 if args.quick else module.DEFAULT_EPISODES)
    return run(
        out,
        episodes=episodes,
        seeds=args.seeds,
        variants=parse_variants(args.variant),
        quick=args.quick,
        workers=args.workers,
        progress=not args.quiet,
    )
