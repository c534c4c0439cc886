"""``dexgrip evaluate``: the greedy high-level policy (or one skill) on random starts."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from dexgrip.cli._common import CliError, echo, positive_int, require_file, seed_int, skill_name
from dexgrip.constants import ORIENT_STARTS

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip evaluate runs/20260101-120000 --episodes 200
  dexgrip evaluate runs/x --episodes 1000 --seed 10000 --workers 2  # seed-0 run's evaluation
  dexgrip evaluate --options runs/x/options --agent runs/x/orient_agent.npz --json eval.json
  dexgrip evaluate --skill rotate_right --agent runs/x/skills/rotate_right.npz
  dexgrip evaluate --skill rotate_right              # the hand-coded gait, same starts
  dexgrip evaluate --skill rotate_right --task-prob 0  # no task starts
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="evaluate a run folder's policy, an options folder + agent, or one skill",
        description="Greedy evaluation on new random orientations (or, with --skill, one "
        "skill from varied starts). Prints the summary; --json writes it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("run", nargs="?", type=Path, default=None, help="a run folder")
    p.add_argument("--options", type=Path, default=None, help="options folder")
    p.add_argument("--agent", type=Path, default=None, help="agent file (.npz)")
    p.add_argument("--skill", type=skill_name, default=None, help="evaluate this skill instead")
    p.add_argument("--episodes", type=positive_int, default=200, help="episodes (default 200)")
    p.add_argument("--seed", type=seed_int, default=12345, help="seed of the starts")
    p.add_argument("--start", choices=ORIENT_STARTS, default=None, help="start")
    p.add_argument(
        "--task-prob",
        type=probability,
        default=None,
        help="--skill: share of task starts (default: as the skill was trained)",
    )
    p.add_argument(
        "--randomize",
        action="store_true",
        help="task: a new gripper per start from the default PhysicsRanges",
    )
    p.add_argument(
        "--sensors", choices=("ideal", "realistic"), default=None, help="task: sensor profile"
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="task: processes that run the starts (the result does not depend on it)",
    )
    p.add_argument("--json", type=Path, default=None, help="write the summary to this file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)


def resolve_policy(
    run: Path | None, options: Path | None, agent: Path | None
) -> tuple[Path, Path, Any]:
    """``(options folder, agent file, OrientTrainingConfig)`` from a run folder (its config)
    or explicit paths (the defaults)."""
    from dexgrip.training.hierarchical import OrientTrainingConfig

    orient = OrientTrainingConfig()
    if run is not None:
        if options is not None or agent is not None:
            raise CliError("give a run folder or --options/--agent, not both")
        from dexgrip.training.pipeline import load_run_config

        if not run.is_dir():
            raise CliError(f"run folder {run} not found")
        orient = load_run_config(run).orient
        options, agent = run / "options", run / "orient_agent.npz"
        require_file(agent, "agent file", "the run has not finished; dexgrip run --resume it")
    if options is None or agent is None:
        raise CliError("give a run folder, or both --options DIR and --agent FILE")
    require_file(options / "manifest.json", "options manifest", "give an options folder")
    require_file(agent, "agent file", "give the high-level agent (.npz)")
    return options, agent, orient


def load_policy(
    run: Path | None, options: Path | None, agent: Path | None
) -> tuple[Any, Any, Any, Path, Path]:
    """``(option set, agent, orient config, options folder, agent file)``, all checked, before
    any env or gripper is opened (a bad file fails here)."""
    from dexgrip.agents import load_agent
    from dexgrip.hierarchy import OptionSet
    from dexgrip.hierarchy.orient_env import ORIENT_ACTION_SPACE, ORIENT_OBSERVATION_SPACE

    options, agent_path, orient = resolve_policy(run, options, agent)
    option_set = OptionSet.load(options)
    policy = load_agent(
        agent_path,
        observation_space=ORIENT_OBSERVATION_SPACE,
        action_space=ORIENT_ACTION_SPACE,
    )
    return option_set, policy, orient, options, agent_path


def open_policy(
    run: Path | None,
    options: Path | None,
    agent: Path | None,
    start: str | None = None,
    **env_kwargs: Any,
) -> tuple[Any, Any, Path, Path]:
    """``(env, agent, options folder, agent file)``: the high-level env as the run made it
    (``make_orient_env`` with the run's start, reward and margin) and its trained agent."""
    option_set, policy, orient, options, agent_path = load_policy(run, options, agent)
    return make_policy_env(option_set, orient, start, **env_kwargs), policy, options, agent_path


def make_policy_env(
    option_set: Any, orient: Any, start: str | None = None, **env_kwargs: Any
) -> Any:
    """The run's high-level env over ``option_set`` (``start`` overrides the run's)."""

    from dexgrip.training.hierarchical import make_orient_env

    if start is not None:
        orient = replace(orient, start=start)
    return make_orient_env(option_set, orient, **env_kwargs)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Evaluate and print."""
    from dexgrip.training.run_folder import atomic_write_json

    if args.skill is not None and (args.randomize or args.sensors or args.workers != 1):
        raise CliError(
            "--randomize, --sensors and --workers apply to the task; drop them with --skill"
        )
    if args.skill is not None:
        summary = _evaluate_skill(args)
    elif args.task_prob is not None:
        raise CliError("--task-prob sets the starts of one --skill; give --skill SKILL")
    else:
        summary = _evaluate_orient(args)
    for k, v in summary.items():
        if isinstance(v, float):
            echo(f"{k:<28} {v:.4g}")
        else:
            echo(f"{k:<28} {v}")
    if args.json is not None:
        atomic_write_json(args.json, summary)
    return 0


def probability(text: str) -> float:
    """A number in [0, 1] (argparse type)."""
    value = float(text)
    if not 0.0 <= value <= 1.0:  # also NaN
        raise argparse.ArgumentTypeError(f"{text!r} is not a probability in [0, 1]")
    return value


def _evaluate_skill(args: argparse.Namespace) -> dict:
    """One skill from the starts it was trained on: a saved agent's own (its training record),
    the hand-coded gait the ones the pipeline's skill of that name trains on, so the two
    compare on the same starts; ``--task-prob`` overrides the share of task starts.

    Only the record's start settings are read (``max_steps``, ``task_prob``,
    ``task_options``), so a record from another version with other keys still works; an
    agent without a record (a copy in an options folder) gets the pipeline's defaults."""

    from dexgrip.cli._common import load_skill_policy, skill_record
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_eval import evaluate_skill, evaluation_starts

    if args.run is not None or args.options is not None:
        raise CliError("--skill evaluates one skill: give --agent FILE (or nothing: hand-coded)")
    policy, mode = load_skill_policy(args.agent, args.skill)
    config = default_config(args.skill)
    found = None if args.agent is None else skill_record(args.agent)
    if found is not None:
        trained = found[1]["config"]
        keys = ("max_steps", "task_prob", "task_options")
        try:
            config = replace(config, **{k: trained[k] for k in keys if k in trained})
        except (TypeError, ValueError) as exc:
            raise CliError(f"{found[0]}: its start settings do not read ({exc})") from exc
    starts = {**evaluation_starts(config), "observation": mode}
    if args.task_prob is not None:
        starts["task_prob"] = args.task_prob
    m = evaluate_skill(args.skill, policy, args.episodes, seed=args.seed, **starts)
    source = "hand_coded" if args.agent is None else str(args.agent)
    return {
        "source": source,
        "starts_from": "record" if found else "defaults",
        **starts,
        **m.to_dict(),
    }


def _evaluate_orient(args: argparse.Namespace) -> dict:
    from tqdm.auto import tqdm

    from dexgrip.training.hierarchical import orient_env_kwargs
    from dexgrip.training.tasks import TaskSeries, run_series, task_pool

    option_set, agent, orient, options, agent_path = load_policy(args.run, args.options, args.agent)
    if args.start is not None:
        orient = replace(orient, start=args.start)
    world: dict[str, Any] = {"randomize": True} if args.randomize else {}
    if args.sensors is not None:
        world["sensors"] = args.sensors
    series = TaskSeries(option_set, agent, args.seed, {**orient_env_kwargs(orient), **world})
    bar = tqdm(total=args.episodes, desc="evaluate", unit="ep", disable=args.quiet)
    try:
        with task_pool(args.workers) as pool:
            res = run_series(
                series,
                0,
                args.episodes,
                pool=pool,
                workers=args.workers,
                on_chunk=lambda part: bar.update(len(part)),
            )
    finally:
        bar.close()
    world = {"randomized": bool(args.randomize), "sensors": args.sensors or "ideal"}
    return {"options": str(options), "agent": str(agent_path), **world, **res.episodes.summary()}
