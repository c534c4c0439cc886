"""``dexgrip record``: a Minari dataset of episodes from any policy, on a skill or the task."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import gymnasium as gym

from dexgrip.cli._common import CliError, echo, positive_int, seed_int, skill_name

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip record --skill rotate_right --steps 10000              # the hand-coded gait
  dexgrip record --skill lift --agent runs/x/skills/lift.npz      # a learned skill
  dexgrip record --skill lower --policy random --sensors realistic --randomize
  dexgrip record --task --run runs/x                              # options + high level
  dexgrip record --task --policy rule --id me/orient/rule-v0      # gaits under the rule
load with: MINARI_DATASETS_PATH=DIR python -c "import minari; minari.load_dataset(ID)"
"""

SKILL_POLICIES = ("gait", "agent", "random")
TASK_POLICIES = ("agent", "rule", "random")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "record",
        help="write a Minari dataset of episodes from a gait, an agent, a run or random",
        description="Play a policy for --steps actions (whole episodes, the last one cut at "
        "the budget) and write them as a Minari dataset: observations, actions, rewards, "
        "terminations, the sensors' readings and the simulator's ground truth in infos, the "
        "settings in the episode and dataset metadata (docs/cli.md).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--skill", type=skill_name, default=None, help="a skill env (Skill-v0)")
    what.add_argument("--task", action="store_true", help="the orientation task (Orient-v0)")
    p.add_argument(
        "--policy",
        default=None,
        help="skill: gait (default), agent, random; task: agent (default with --run or "
        "--agent), rule (default otherwise), random",
    )
    p.add_argument("--agent", type=Path, default=None, help="agent file (.npz)")
    p.add_argument("--run", type=Path, default=None, help="task: a run folder's policy")
    p.add_argument("--options", type=Path, default=None, help="task: options folder")
    p.add_argument("--steps", type=positive_int, default=10_000, help="actions (default 10000)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the resets and of random")
    p.add_argument("--id", default=None, help="dataset id (default dexgrip/SKILL/POLICY-v0)")
    p.add_argument(
        "--datasets-dir",
        type=Path,
        default=None,
        help="Minari root (default MINARI_DATASETS_PATH, else ~/.minari/datasets)",
    )
    p.add_argument(
        "--obs-mode", choices=("discrete", "continuous"), default="discrete", help="skill obs"
    )
    p.add_argument("--sensors", choices=("ideal", "realistic"), default=None, help="sensors")
    p.add_argument(
        "--randomize", action="store_true", help="a new gripper per episode (PhysicsRanges)"
    )
    p.add_argument(
        "--max-episode-steps", type=positive_int, default=None, help="truncate episodes here"
    )
    p.add_argument("--force", action="store_true", help="replace an existing dataset")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_record)


def _policy_kind(args: argparse.Namespace) -> str:
    """The policy asked for, checked against the env and the files given."""
    if args.skill is not None:
        for flag in ("run", "options"):
            if getattr(args, flag) is not None:
                raise CliError(f"--{flag} belongs to --task; a skill takes --agent FILE")
        kind = args.policy or ("agent" if args.agent is not None else "gait")
        allowed = SKILL_POLICIES
    else:
        learned = args.run is not None or args.agent is not None
        kind = args.policy or ("agent" if learned else "rule")
        allowed = TASK_POLICIES
    if kind not in allowed:
        env = f"--skill {args.skill}" if args.skill else "--task"
        raise CliError(f"unknown policy {kind!r} for {env}; choose one of {', '.join(allowed)}")
    if kind == "agent" and args.agent is None and args.run is None:
        need = "--agent FILE" if args.skill else "--run RUN or --options DIR --agent FILE"
        raise CliError(f"--policy agent needs {need}")
    if kind != "agent" and (args.agent is not None or args.run is not None):
        raise CliError(f"--policy {kind} plays no agent; drop --agent/--run or use --policy agent")
    return kind


def _world(args: argparse.Namespace) -> dict[str, Any]:
    world: dict[str, Any] = {}
    if args.sensors is not None:
        world["sensors"] = args.sensors
    if args.randomize:
        world["randomize"] = True
    if args.max_episode_steps is not None:
        world["max_episode_steps"] = args.max_episode_steps
    return world


def _skill_env_and_policy(args: argparse.Namespace, kind: str) -> tuple[Any, Any]:

    from dexgrip.cli._common import load_skill_policy
    from dexgrip.envs.actions import N_ACTIONS
    from dexgrip.training.recording import GaitPolicy, RandomActions, SkillAgentPolicy

    if kind == "agent":
        if args.obs_mode != "discrete":
            raise CliError("a skill agent acts on levels: drop --obs-mode continuous")
        agent, mode = load_skill_policy(args.agent, args.skill)
        policy: Any = SkillAgentPolicy(agent, mode, str(args.agent))
    elif kind == "gait":
        policy = GaitPolicy(args.skill)
    else:
        policy = RandomActions(N_ACTIONS, args.seed)
    env = gym.make("dexgrip/Skill-v0", skill=args.skill, obs_mode=args.obs_mode, **_world(args))
    return env, policy


def _task_env_and_policy(args: argparse.Namespace, kind: str) -> tuple[Any, Any]:
    from dexgrip.hierarchy.orient_env import ORIENT_ACTION_SPACE
    from dexgrip.training.hierarchical import OrientTrainingConfig, make_orient_env
    from dexgrip.training.recording import HighLevelPolicy, RandomActions, RulePolicy

    if args.obs_mode != "discrete":
        raise CliError("--obs-mode applies to --skill; the task observes its 33 states")
    if kind == "agent":
        from dexgrip.cli.evaluate import load_policy

        _, agent, orient, options, agent_path = load_policy(args.run, args.options, args.agent)
        policy: Any = HighLevelPolicy(agent, str(agent_path), str(options))
    else:
        if args.options is not None and not (args.options / "manifest.json").is_file():
            raise CliError(f"options manifest {args.options / 'manifest.json'} not found")
        options, orient = args.options, OrientTrainingConfig()
        source = "" if options is None else str(options)
        policy = (
            RulePolicy(source)
            if kind == "rule"
            else RandomActions(int(ORIENT_ACTION_SPACE.n), args.seed)
        )
    folder = None if options is None else str(options)  # a path keeps the spec serialisable
    return make_orient_env(folder, orient, **_world(args)), policy


def cmd_record(args: argparse.Namespace) -> int:
    """Record and write the dataset."""
    from tqdm.auto import tqdm

    from dexgrip.training.datasets import check_new, require_minari
    from dexgrip.training.recording import record

    require_minari()  # a DatasetError (one line) with the install hint
    kind = _policy_kind(args)
    if args.datasets_dir is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(args.datasets_dir.resolve())
    dataset_id = args.id or f"dexgrip/{args.skill or 'orient'}/{kind}-v0"
    check_new(dataset_id, force=args.force)  # before any episode is played
    make = _skill_env_and_policy if args.skill else _task_env_and_policy
    env, policy = make(args, kind)
    try:
        with tqdm(total=args.steps, desc="record", unit="act", disable=args.quiet) as bar:
            dataset = record(
                dataset_id,
                env,
                policy,
                args.steps,
                seed=args.seed,
                force=args.force,
                progress=bar.update,
            )
    finally:
        env.close()
    path = Path(dataset.storage.data_path).parent
    echo(f"dataset {dataset_id}: {dataset.total_episodes} episodes, {dataset.total_steps} actions")
    echo(f"wrote {path}")
    return 0
