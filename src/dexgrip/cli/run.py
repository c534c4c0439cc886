"""``dexgrip run`` (the main job) and ``dexgrip train-orient`` (the high level only)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from dexgrip.cli._common import (
    CliError,
    add_config_flags,
    add_output_flags,
    build_layer,
    config_flags_given,
    echo,
)

RUN_EPILOG = """examples:
  dexgrip run --quick                      # a few minutes: learned skills, high level, summary
  dexgrip run --skills hand-coded --out runs/hc
  dexgrip run --config my.toml --seed 3 --set orient.alpha=0.3
  dexgrip run --out runs/long --resume     # continue after a crash or kill -9
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="the main job: train the 8 skills and the high level, evaluate, summarise",
        description="Train the eight skills (or use hand-coded gaits), freeze them, learn the "
        "high level with SMDP Dyna-Q (orient.algorithm), evaluate the greedy policy on random "
        "orientations and write a run folder (config, agents, options, curves, plots, "
        "summary.json).",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--skills",
        default=None,
        metavar="learned|hand-coded|DIR",
        help="learn the skills (default), use the hand-coded gaits, or an options folder",
    )
    _common_run_flags(p)
    p.set_defaults(func=cmd_run, skills_flag=True)

    o = sub.add_parser(
        "train-orient",
        help="learn the high level over an options folder or the hand-coded gaits",
        description="High-level learning only (SMDP Dyna-Q over frozen options), then "
        "greedy evaluation; writes a run folder like `dexgrip run`.",
        epilog="examples:\n  dexgrip train-orient --hand-coded --episodes 50\n"
        "  dexgrip train-orient --options runs/x/options --out runs/hl",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = o.add_mutually_exclusive_group()
    src.add_argument("--options", type=Path, default=None, help="options folder (manifest.json)")
    src.add_argument("--hand-coded", action="store_true", help="the eight hand-coded gaits")
    _common_run_flags(o, skills=False)
    o.set_defaults(func=cmd_train_orient, skills_flag=False)


def _common_run_flags(p: argparse.ArgumentParser, *, skills: bool = True) -> None:
    add_output_flags(p, out_help="run folder (default runs/<UTC timestamp>)")
    p.add_argument(
        "--resume", action="store_true", help="continue the run in --out (after a crash)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    add_config_flags(p, skills=skills)


def _execute(args: argparse.Namespace, extra: dict[str, Any], command: str) -> int:
    # imported here, not on top: the training modules take about 0.4 s to import (measured:
    # dexgrip.training.config 0.68 s, dexgrip.cli.main 0.28 s), which every other command and
    # every --help would pay
    from dexgrip.training.config import resolve
    from dexgrip.training.pipeline import run_pipeline, summary_table
    from dexgrip.training.run_folder import default_run_dir

    if args.resume:
        if args.out is None:
            raise CliError("--resume needs --out DIR, the folder of the run to continue")
        given = config_flags_given(args)
        if given:
            raise CliError(
                f"--resume takes the config from {args.out}/config.json; drop {', '.join(given)}"
            )
        if args.force:
            raise CliError("--resume and --force exclude each other; choose one")
        cfg = None
    else:
        cfg = resolve(build_layer(args, extra), source=str(args.config or "flags"))
    out = args.out or default_run_dir()

    def announce(folder: Path) -> None:
        if not args.quiet:
            echo(f"run folder: {folder}", file=sys.stderr)

    try:
        summary = run_pipeline(
            out,
            cfg,
            resume=args.resume,
            force=args.force,
            quiet=args.quiet,
            command=command,
            plots=not args.no_plots,
            on_start=announce,
        )
    except KeyboardInterrupt:
        echo(
            f"dexgrip: interrupted; continue with: {command} --out {out} --resume",
            file=sys.stderr,
        )
        return 130
    echo(summary_table(summary))
    echo(f"\nrun folder: {out}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """``dexgrip run``."""
    extra: dict[str, Any] = {}
    if args.skills is not None:
        extra = {"run": {"skills": args.skills}}
    return _execute(args, extra, "dexgrip run")


def cmd_train_orient(args: argparse.Namespace) -> int:
    """``dexgrip train-orient``."""
    extra: dict[str, Any] = {}
    if args.options is not None:
        if not (args.options / "manifest.json").is_file():
            raise CliError(
                f"{args.options} is not an options folder (no manifest.json); give the "
                "options/ folder of a run, or --hand-coded"
            )
        extra = {"run": {"skills": str(args.options)}}
    elif args.hand_coded:
        extra = {"run": {"skills": "hand-coded"}}
    elif not args.resume:
        raise CliError("train-orient needs --options DIR or --hand-coded")
    args.skills = None
    return _execute(args, extra, "dexgrip train-orient")
