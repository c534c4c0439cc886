"""The ``dexgrip`` command: the main job, training, evaluation, videos, plots, sweeps, hardware.

Every subcommand lives in its own module of :mod:`dexgrip.cli` and has ``--help``. Problems
with the input (unknown config keys, bad values, missing or corrupt files, wrong skill names)
end with one line on stderr and exit code 2, never a traceback (``DEXGRIP_DEBUG=1`` shows it).
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before anything loads MuJoCo

from dexgrip._version import __version__
from dexgrip.cli import (
    evaluate,
    hw,
    plot,
    record,
    render,
    reproduce,
    robustness,
    run,
    sweep,
    train_skill,
)
from dexgrip.cli._common import CliError, configure_logging

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser."""
    parser = argparse.ArgumentParser(
        prog="dexgrip",
        description="Hierarchical RL for dexterous manipulation on the FESTO four-finger "
        "gripper (simulated in MuJoCo, or real over CAN). Start with: dexgrip run --quick",
    )
    parser.add_argument("--version", action="version", version=f"dexgrip {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run.add_parsers(sub)
    train_skill.add_parsers(sub)
    evaluate.add_parsers(sub)
    render.add_parsers(sub)
    plot.add_parsers(sub)
    sweep.add_parsers(sub)
    reproduce.add_parsers(sub)
    robustness.add_parsers(sub)
    record.add_parsers(sub)
    hw.add_parsers(sub)
    return parser


def _errors() -> tuple[type[BaseException], ...]:
    # imported here, not at the top: startup time (see dexgrip.cli)
    from dexgrip.agents import AgentFileError
    from dexgrip.backends import HardwareError
    from dexgrip.hierarchy import OptionSetError
    from dexgrip.training.config import ConfigError
    from dexgrip.training.run_folder import RunFolderError

    return (
        CliError,
        ConfigError,
        RunFolderError,
        OptionSetError,
        AgentFileError,
        HardwareError,
        FileNotFoundError,
        NotADirectoryError,
        PermissionError,
        ValueError,
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging()
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("dexgrip: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except _errors() as exc:
        if os.environ.get("DEXGRIP_DEBUG"):
            raise
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"dexgrip {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
