"""``dexgrip train-skill SKILL``: learn one low-level skill and evaluate it."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from dexgrip.cli._common import (
    CliError,
    add_output_flags,
    echo,
    nonneg_int,
    positive_int,
    seed_int,
    skill_name,
)

EPILOG = """examples:
  dexgrip train-skill rotate_right --episodes 500 --out runs/rr
  dexgrip train-skill lift --set algorithm='"Sarsa"' --set alpha=0.1
  dexgrip train-skill rotate_x_pos --config skill.toml   # a [skill] table (and [skill.NAME])
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-skill",
        help="learn one low-level skill (tabular TD) and evaluate it",
        description="Train SKILL with its tuned defaults (dexgrip.training.skills."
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


def cmd_train_skill(args: argparse.Namespace) -> int:
    """Train, save, evaluate one skill."""
    from tqdm.auto import tqdm

    from dexgrip.training.config import load_toml, merge, parse_set, resolve
    from dexgrip.training.pipeline import EVAL_SEED_OFFSET, SKILL_COLUMNS
    from dexgrip.training.run_folder import (
        RunFolder,
        atomic_write_csv,
        atomic_write_json,
        default_run_dir,
    )
    from dexgrip.training.skills import evaluate_skill, evaluation_starts, train_skill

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
    if args.seed is not None:
        layer = merge(layer, {"run": {"seed": args.seed}})
    cfg = resolve(layer, source=str(args.config or "flags"))
    scfg = cfg.skill_config(args.skill)
    # the pipeline gives skill i the seed seed + i; here the seed is the seed itself
    scfg = replace(scfg, seed=cfg.seed)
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
    res.agent.save(out / f"{args.skill}.npz")
    eps = res.episodes
    atomic_write_csv(
        out / f"{args.skill}.csv",
        SKILL_COLUMNS,
        zip(range(len(eps)), eps.returns, eps.lengths, eps.reward_per_step, strict=True),
    )
    metrics = evaluate_skill(
        args.skill,
        res.agent,
        args.eval_episodes,
        seed=scfg.seed + EVAL_SEED_OFFSET,
        **evaluation_starts(scfg),
    )
    record = {
        "skill": args.skill,
        "config": scfg.to_dict(),
        "episodes": len(eps),
        "wall_seconds": res.wall_seconds,
        "total_seconds": time.perf_counter() - t0,
        "env_steps": res.env_steps,
        "demo": res.demo,
        "metrics": metrics.to_dict(),
    }
    atomic_write_json(out / f"{args.skill}.json", record)
    m = metrics
    echo(
        f"{args.skill}: {len(eps)} episodes in {res.wall_seconds:.1f} s; greedy over "
        f"{m.episodes} episodes: success {m.success_rate:.0%}, drops {m.drop_rate:.0%}, "
        f"{m.progress_per_action:.2f} {m.unit}/action, reward/step {m.reward_per_step:.3f}"
    )
    echo(f"agent: {out / (args.skill + '.npz')}")
    return 0
