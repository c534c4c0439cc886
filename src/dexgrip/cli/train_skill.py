"""``dexgrip train-skill SKILL``: learn one low-level skill and evaluate it;
``dexgrip train-skills OUT``: learn several in parallel and print how they compare with the
random policy and the hand-coded gaits."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from dexgrip.cli._common import (
    CliError,
    add_output_flags,
    echo,
    nonneg_int,
    positive_int,
    seed_int,
    skill_name,
)
from dexgrip.envs.observations import AGENT_VIEWS

EPILOG = """examples:
  dexgrip train-skill rotate_right --episodes 500 --out runs/rr
  dexgrip train-skill lift --set algorithm='"Sarsa"' --set alpha=0.1
  dexgrip train-skill rotate_x_pos --config skill.toml   # a [skill] table (and [skill.NAME])
"""
SKILLS_EPILOG = """examples:
  dexgrip train-skills runs/skills                      # all eight, default configs
  dexgrip train-skills runs/rot --skills rotate_left,rotate_right --max-actions 5000
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-skill",
        help="learn one low-level skill (tabular TD) and evaluate it",
        description="Train SKILL with its tuned defaults (dexgrip.training.skill_config."
        "default_config), overridden by --config ([skill] / [skill.SKILL] tables) and flags; "
        "writes SKILL.npz (agent), SKILL.csv (curve), SKILL.json (config, metrics).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("skill", type=skill_name, help="lift, rotate_x_pos, ..., lower")
    add_output_flags(p, out_help="output folder (default runs/skill-SKILL/<timestamp>)")
    p.add_argument("--config", type=Path, default=None, help="TOML file with a [skill] table")
    p.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="a SkillTrainingConfig field, e.g. --set alpha=0.1 (repeatable)",
    )
    p.add_argument("--seed", type=seed_int, default=None, help="seed (default 0)")
    p.add_argument("--episodes", type=nonneg_int, default=None, help="training episodes")
    p.add_argument(
        "--max-actions",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="online training actions (default 20000; 0 = episodes only)",
    )
    p.add_argument(
        "--eval-episodes", type=positive_int, default=20, help="greedy evaluation episodes"
    )
    p.set_defaults(func=cmd_train_skill)
    add_skills_parser(sub)


# The library is imported inside the commands: importing the training stack at module top
# adds 0.6 s to every ``dexgrip`` call, ``--help`` included (python -X importtime, 2 cores).


def _for_skill(table: dict[str, Any], skill: str) -> dict[str, Any]:
    """A ``[skill]`` table for ``skill`` alone: its keys for every skill moved into
    ``[skill.SKILL]`` (whose own keys win), the other skills' tables dropped (unchanged if a
    skill's entry is not a table, for the config's own error). ``train-skill``
    trains one skill, so a value that another skill refuses (``objective = "task"`` for
    ``lower``) must not stop it."""
    from dexgrip.constants import SKILLS

    if any(k in SKILLS and not isinstance(v, dict) for k, v in table.items()):
        return table  # the config names the value that is not a table
    shared = {k: v for k, v in table.items() if k not in SKILLS}
    return {skill: {**shared, **table.get(skill, {})}}


def _skill_config(args: argparse.Namespace) -> Any:
    """The skill's config from its defaults, ``--config``, ``--set`` and the flags."""
    from dexgrip.training.config import load_toml, merge, parse_set, resolve

    layer: dict = {}
    if args.config is not None:
        layer = load_toml(args.config)
        unknown = set(layer) - {"skill"}
        if unknown:
            raise CliError(f"{args.config}: train-skill reads only a [skill] table, not {unknown}")
    flags: dict = {}
    if args.episodes is not None:
        flags["episodes"] = args.episodes
    if args.max_actions is not None:
        flags["max_actions"] = args.max_actions
    sets = parse_set([f"skill.{s}" for s in args.set or []])
    layer = merge(merge(layer, {"skill": flags}), sets)
    layer["skill"] = _for_skill(layer.get("skill", {}), args.skill)
    if args.seed is not None:
        layer = merge(layer, {"run": {"seed": args.seed}})
    cfg = resolve(layer, source=str(args.config or "flags"))
    scfg = cfg.skill_config(args.skill)
    # the pipeline gives skill i the seed seed + i; here the seed is the seed itself
    return replace(scfg, seed=cfg.seed)


def cmd_train_skill(args: argparse.Namespace) -> int:
    """Train, save, evaluate one skill."""
    from tqdm.auto import tqdm

    from dexgrip.training.run_folder import RunFolder, atomic_write_json, default_run_dir
    from dexgrip.training.skill_eval import EVAL_SEED_OFFSET, evaluate_skill, evaluation_starts
    from dexgrip.training.skill_trainer import skill_record, train_skill, write_skill_files

    scfg = _skill_config(args)
    out = args.out or default_run_dir(Path("runs") / f"skill-{args.skill}")
    RunFolder(out).prepare(force=args.force)
    atomic_write_json(out / "config.json", {"skill": args.skill, "config": scfg.to_dict()})
    bar = tqdm(total=scfg.episodes, desc=args.skill, unit="ep", disable=args.quiet)
    rps: list[float] = []

    def progress(stats) -> None:
        rps.append(stats.return_ / max(stats.length, 1))
        bar.set_postfix(rps=f"{sum(rps[-25:]) / len(rps[-25:]):.3f}", refresh=False)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        res = train_skill(args.skill, scfg, callback=progress)
    finally:
        bar.close()
    eps = res.episodes
    evaluated: dict = {}

    def record() -> dict:
        evaluated["metrics"] = evaluate_skill(
            args.skill,
            res.agent,
            args.eval_episodes,
            seed=scfg.seed + EVAL_SEED_OFFSET,
            **evaluation_starts(scfg),
        )
        return skill_record(
            res,
            total_seconds=time.perf_counter() - t0,
            metrics=evaluated["metrics"].to_dict(),
        )

    write_skill_files(out, res, record)
    m = evaluated["metrics"]
    echo(
        f"{args.skill}: {len(eps)} episodes in {res.wall_seconds:.1f} s; greedy over "
        f"{m.episodes} episodes: success {m.success_rate:.0%}, drops {m.drop_rate:.0%}, "
        f"{m.progress_per_action:.2f} {m.unit}/action, reward/step {m.reward_per_step:.3f}"
    )
    echo(f"agent: {out / (args.skill + '.npz')}")
    return 0


def add_skills_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-skills",
        help="learn several skills in parallel and compare them with random and hand-coded",
        description="Train skills with their default configs (in --workers processes), "
        "evaluate learned vs random vs hand-coded from varied and grasp starts (and the "
        "rotations chained), print a Markdown table; writes SKILL.npz/csv/json and "
        "results.json into OUT.",
        epilog=SKILLS_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "out", type=Path, help="folder for SKILL.npz, SKILL.csv, SKILL.json and results.json"
    )
    p.add_argument("--skills", default="all", help="comma-separated names or 'all'")
    p.add_argument("--workers", type=positive_int, default=2, help="parallel training processes")
    p.add_argument("--eval-episodes", type=positive_int, default=30, help="episodes per policy")
    p.add_argument("--seed", type=seed_int, default=0, help="training seed")
    p.add_argument("--eval-seed", type=seed_int, default=123, help="evaluation seed")
    p.add_argument(
        "--max-actions",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="online training actions per skill (default 20000; 0 = episodes only)",
    )
    p.add_argument("--no-demos", action="store_true", help="no hand-coded initial policy")
    p.add_argument(
        "--observation",
        choices=AGENT_VIEWS,
        default=None,
        help="the agents' view (default: each config's)",
    )
    p.set_defaults(func=cmd_train_skills)


def _row(m: Any) -> str:
    return (
        f"{m.reward_per_step:6.2f} | {m.progress_per_action:5.2f} | {m.drop_rate:4.2f} | "
        f"{m.success_rate:4.2f}"
    )


#: The start distributions of the comparison: the training one, and the grasp posture alone.
COMPARED_STARTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("varied", {}),
    ("grasp", {"warmup_steps": 0, "chain_prob": 0.0}),
)
#: The chains of the comparison: name, option steps, end at the grasp levels.
COMPARED_CHAINS = (("chain", (5, 40), False), ("chain_grasp", (4, 40), True))


def _compare_skill(skill: str, res: Any, args: argparse.Namespace) -> dict[str, Any]:
    """Learned, random and hand-coded ``skill`` from both start distributions (table rows)."""
    from dexgrip.envs.scripted import HandCodedSkill
    from dexgrip.training.skill_eval import RandomPolicy, evaluate_skill

    entry: dict[str, Any] = {
        "wall_seconds": res.wall_seconds,
        "env_steps": res.env_steps,
        "states": res.agent.table.n_rows,
        "memory_bytes": res.agent.memory_bytes(),
    }
    for dist, kw in COMPARED_STARTS:
        for pname, policy in (
            ("learned", res.agent),
            ("random", RandomPolicy(args.eval_seed)),
            ("hand-coded", HandCodedSkill(skill)),
        ):
            view = res.config.observation if pname == "learned" else "measured"
            m = evaluate_skill(
                skill, policy, args.eval_episodes, seed=args.eval_seed, observation=view, **kw
            )
            entry[f"{dist}/{pname}"] = m.to_dict()
            cost = f"{res.wall_seconds:.0f} | {res.env_steps}" if pname == "learned" else "|"
            echo(f"| {skill} | {dist} | {pname} | {_row(m)} | {cost} |")
    return entry


def _compare_chains(rot: list[str], results: dict, args: argparse.Namespace) -> dict[str, Any]:
    """The learned and the hand-coded rotations run back to back."""
    from dexgrip.envs.scripted import HandCodedSkill
    from dexgrip.training.skill_eval import evaluate_chain

    out: dict[str, Any] = {}
    learned_views = {s: results[s].config.observation for s in rot}
    for pname, pols, views in (
        ("learned", {s: results[s].agent for s in rot}, learned_views),
        ("hand-coded", {s: HandCodedSkill(s) for s in rot}, "measured"),
    ):
        for key, steps, at_grasp in COMPARED_CHAINS:
            c = evaluate_chain(
                pols,
                args.eval_episodes,
                seed=args.eval_seed,
                observation=views,
                option_steps=steps,
                end_at_grasp=at_grasp,
            )
            out[f"{key}/{pname}"] = c.to_dict()
            per = ", ".join(f"{k} {v:.2f}" for k, v in c.progress_per_action.items())
            echo(f"{key} {pname}: {c.drops}/{c.options} options dropped; deg/action: {per}")
    return out


def cmd_train_skills(args: argparse.Namespace) -> int:
    """Train skills in parallel, evaluate learned vs random vs hand-coded, print a table."""
    from dexgrip.constants import SKILLS
    from dexgrip.envs.skills import ROTATIONS
    from dexgrip.training.run_folder import atomic_write_json
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_trainer import train_skills

    names = (
        list(SKILLS) if args.skills == "all" else [skill_name(s) for s in args.skills.split(",")]
    )
    over: dict[str, Any] = {"seed": args.seed}
    if args.max_actions is not None:
        over["max_actions"] = args.max_actions or None  # 0: episodes only, as in train-skill
    if args.no_demos:
        over["demo_episodes"] = 0
    if args.observation is not None:
        over["observation"] = args.observation
    configs = {s: default_config(s, **over) for s in names}
    t0 = time.perf_counter()
    results = train_skills(names, configs, out_dir=args.out, workers=args.workers)
    train_wall = time.perf_counter() - t0
    report: dict[str, Any] = {"train_wall_seconds": train_wall, "skills": {}}
    echo(f"trained {len(names)} skills in {train_wall:.0f} s wall ({args.workers} workers)")
    echo(
        "| skill | start | policy | reward/step | deg or mm/action | drop rate | success |"
        " train s | env steps |"
    )
    echo("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for s in names:
        report["skills"][s] = _compare_skill(s, results[s], args)
    rot = [s for s in names if s in ROTATIONS]
    if rot:
        report.update(_compare_chains(rot, results, args))
    atomic_write_json(args.out / "results.json", report)
    return 0
