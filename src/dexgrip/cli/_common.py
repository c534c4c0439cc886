"""Helpers shared by the ``dexgrip`` subcommands: errors, config flags, output."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dexgrip.constants import ORIENT_STARTS, SKILLS

__all__ = [
    "CliError",
    "add_config_flags",
    "add_output_flags",
    "build_layer",
    "configure_logging",
    "echo",
    "skill_name",
]


class CliError(Exception):
    """A usage problem: printed as one line, exit code 2."""


def skill_name(value: str) -> str:
    """argparse type: one of the eight skill names."""
    if value not in SKILLS:
        raise argparse.ArgumentTypeError(
            f"unknown skill {value!r}; choose one of {', '.join(SKILLS)}"
        )
    return value


def positive_int(value: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{value} must be >= 1")
    return n


def nonneg_int(value: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"{value} must be >= 0")
    return n


def seed_int(value: str) -> int:
    """argparse type: a seed, an integer >= 0 (numpy's generators take no negative seeds)."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer seed") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"{value}: a seed must be an integer >= 0")
    return n


def add_output_flags(p: argparse.ArgumentParser, *, out_help: str = "output folder") -> None:
    """``--out``, ``--force``, ``--quiet``."""
    p.add_argument("--out", type=Path, default=None, help=out_help)
    p.add_argument(
        "--force", action="store_true", help="write into a non-empty --out folder (start over)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars (for CI and logs)")


#: Flags that change the config (must not be given with --resume); dest -> (table, key).
CONFIG_FLAGS: dict[str, tuple[str, str]] = {
    "seed": ("run", "seed"),
    "workers": ("run", "workers"),
    "checkpoint_every": ("run", "checkpoint_every"),
    "skill_eval_episodes": ("run", "skill_eval_episodes"),
    "episodes": ("orient", "episodes"),
    "eval_episodes": ("orient", "eval_episodes"),
    "start": ("orient", "start"),
    "skill_episodes": ("skill", "episodes"),
    "skill_max_actions": ("skill", "max_actions"),
    "randomize": ("randomize", "evaluate"),
    "sensors": ("randomize", "sensors"),
}


def add_config_flags(p: argparse.ArgumentParser, *, skills: bool = True) -> None:
    """Flags of the main job's config (defaults ``None`` = take the config file's value)."""
    g = p.add_argument_group("configuration (flags override --config)")
    g.add_argument("--config", type=Path, default=None, help="TOML config file (see docs/cli.md)")
    g.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="TABLE.KEY=VALUE",
        help="set any config key, e.g. --set orient.alpha=0.3 (repeatable)",
    )
    g.add_argument("--quick", action="store_true", help="a small budget: a few minutes")
    g.add_argument("--seed", type=seed_int, default=None, help="seed of the whole run (default 0)")
    _add_high_level_flags(g)
    if skills:
        _add_skill_flags(g)


def _add_high_level_flags(g: argparse._ArgumentGroup) -> None:
    """The flags of ``[orient]``, ``[randomize]`` and ``run.checkpoint_every``."""
    g.add_argument(
        "--episodes",
        type=nonneg_int,
        default=None,
        help="high-level training episodes (default 60)",
    )
    g.add_argument(
        "--eval-episodes",
        type=nonneg_int,
        default=None,
        help="greedy evaluation episodes on random orientations (default 1000)",
    )
    g.add_argument(
        "--randomize",
        choices=("on", "off"),
        default=None,
        type=str.lower,
        help="a second evaluation on randomised grippers (default on; [randomize] ranges)",
    )
    g.add_argument(
        "--sensors",
        choices=("ideal", "realistic"),
        default=None,
        help="sensor profile of the randomised evaluation (default realistic)",
    )
    g.add_argument(
        "--start",
        choices=ORIENT_STARTS,
        default=None,
        help="high-level start posture (default rest)",
    )
    g.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=None,
        help="high-level training episodes between checkpoints (default 5)",
    )


def _add_skill_flags(g: argparse._ArgumentGroup) -> None:
    """The flags of the skill phase."""
    g.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes for skill training, qualification and evaluation (default 2)",
    )
    g.add_argument(
        "--skill-episodes",
        type=nonneg_int,
        default=None,
        help="training episodes per skill (default 3000)",
    )
    g.add_argument(
        "--skill-max-actions",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="online training actions per skill (default 20000; 0 = episodes only)",
    )
    g.add_argument(
        "--skill-eval-episodes",
        type=positive_int,
        default=None,
        help="greedy evaluation episodes per learned skill (default 20)",
    )


def config_flags_given(args: argparse.Namespace) -> list[str]:
    """Names of the config-changing flags given on the command line."""
    given = [f"--{d.replace('_', '-')}" for d in CONFIG_FLAGS if getattr(args, d, None) is not None]
    for name in ("config", "set"):
        if getattr(args, name, None):
            given.append(f"--{name}")
    if getattr(args, "quick", False):
        given.append("--quick")
    if getattr(args, "skills", None) is not None:
        given.append("--skills")
    return given


def build_layer(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """defaults < ``--quick`` < ``--config`` < ``extra`` < flags < ``--set``, merged."""
    # (the training modules are imported when a command runs, not with the parser: they
    # take about 0.4 s, which every --help would pay; see cli/run.py)
    from dexgrip.training.config import QUICK, load_toml, merge, parse_set

    layer: dict[str, Any] = {}
    if getattr(args, "quick", False):
        layer = merge(layer, QUICK)
    if getattr(args, "config", None) is not None:
        layer = merge(layer, load_toml(args.config))
    if extra:
        layer = merge(layer, extra)
    flags: dict[str, Any] = {}
    for dest, (table, key) in CONFIG_FLAGS.items():
        v = getattr(args, dest, None)
        if dest == "randomize" and v is not None:
            v = v == "on"
        if v is not None:
            flags.setdefault(table, {})[key] = v
    layer = merge(layer, flags)
    return merge(layer, parse_set(getattr(args, "set", None)))


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a record comes (tests replace it)."""

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(logging.Formatter("%(message)s"))

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass


def configure_logging(level: int = logging.WARNING) -> None:
    """The library's records from ``level`` up (loggers under ``dexgrip``) as plain lines on
    stderr: what a command shows besides its progress bars and its own output."""
    log = logging.getLogger("dexgrip")
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        log.addHandler(_StderrHandler())
    log.setLevel(level)
    log.propagate = False


def echo(msg: str = "", *, file: Any = None) -> None:
    """Print one line (stdout by default), flushed."""
    print(msg, file=file or sys.stdout, flush=True)


def require_file(path: Path, what: str, fix: str) -> Path:
    """``path`` if it is a file, else a :class:`CliError` naming it."""
    if not Path(path).is_file():
        raise CliError(f"{what} {path} not found; {fix}")
    return Path(path)


def run_dir_arg(value: str) -> Path:
    """argparse type: an existing folder."""
    p = Path(value)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"folder {value!r} not found")
    return p


Handler = Callable[[argparse.Namespace], int]


def set_mujoco_gl() -> None:
    """Offscreen rendering through EGL unless the user chose a backend."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def skill_record(agent: Path) -> tuple[Path, dict[str, Any]] | None:
    """``(file, record)`` of a saved skill agent's training record: ``SKILL.json`` beside a
    run's ``skills/SKILL.npz``, or ``config.json`` in a ``train-skill`` folder (with its
    ``skill`` and training ``config``); ``None`` if neither reads."""
    for meta in (agent.with_suffix(".json"), agent.parent / "config.json"):
        try:
            record = json.loads(meta.read_text(encoding="utf-8"))
            str(record["skill"]), str(record["config"]["observation"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        return meta, record
    return None


def load_skill_policy(agent: Path | None, skill: str) -> tuple[Any, str]:
    """``(policy, observation mode)``: the hand-coded gait, or a saved skill agent.

    The skill and observation mode are read from ``SKILL.json`` beside the agent (a run's
    ``skills/``) or ``config.json`` in its folder (``train-skill``); a file trained for another
    skill, or one that is not a skill agent, is a :class:`CliError`. Without a record the mode
    is inferred from the agent (``hierarchy.options.agent_view``: its label, else its space, 26
    values = ``"sensed"``, 24 = ``"both"``, 12 = ``"measured"``).
    """
    if agent is None:
        from dexgrip.envs.scripted import HandCodedSkill  # (here: not with the parser)

        return HandCodedSkill(skill), "measured"
    from dexgrip.agents import load_agent
    from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, agent_view

    require_file(agent, "agent file", "give a skill agent (.npz)")
    policy = load_agent(agent)
    observes = agent_view(policy)
    if observes is None or policy.action_space != SKILL_ACTION_SPACE:
        raise CliError(
            f"{agent} is not a skill agent (it acts on {policy.observation_space} with "
            f"{policy.action_space}); give a skill's .npz (train-skill, or a run's skills/)"
        )
    found = skill_record(agent)
    meta, record = found if found is not None else (agent, None)
    trained_for = str(record["skill"]) if record else ""
    mode = str(record["config"]["observation"]) if record else ""
    if trained_for and trained_for != skill:
        raise CliError(
            f"{agent} was trained for skill {trained_for!r} ({meta.name}), not {skill!r}; "
            f"pass --skill {trained_for} or that skill's agent"
        )
    observes = agent_view(policy, recorded=mode or None) or observes
    if mode and mode != observes:
        what = (
            f"is labelled {observes!r}"
            if policy.labels.get("observation")
            else (f"observes {policy.observation_space}")
        )
        raise CliError(
            f"{meta} says observation {mode!r}, but {agent.name} {what}; the record does not "
            "belong to this agent"
        )
    return policy, observes
