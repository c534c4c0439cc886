"""Each learned skill of a run folder inside the high-level task, among the hand-coded gaits.

python tools/skills_in_context.py RUN [--episodes 60] [--explore 0.3] [--seed 4242]
                                 [--learned home_at_end=false ...] [--only SKILL ...]
                                 [--observation VIEW]

``RUN``: a run folder (its ``skills/`` and config), or a folder of ``SKILL.npz`` files as
``dexgrip train-skill --out`` writes them (with the default run config). For the gaits alone
and then for each skill of ``RUN/skills`` swapped in alone (the other
seven stay gaits), ``--episodes`` tasks of ``dexgrip/Orient-v0`` from ``--seed`` are run by
the hand-coded high level with ``--explore`` random options
(``dexgrip.training.qualify.trial_in_context``, the trial that qualification runs, without
its one-by-one acceptance). Prints a Markdown table: success, drops in all tasks, the
median low-level actions per task, the runs of the swapped-in skill with the drops and the
low-level actions per run charged to them, and against the gaits on the same tasks the median
paired difference of low-level actions per task with the sign test's one-sided p of fewer
(``dexgrip.training.qualify.compare``). The learned options are frozen as today's
``dexgrip.training.freezing.learned_option`` freezes them (a run frozen before
``home_at_end`` ended them with ``--learned home_at_end=false --learned
stop_at_home=true``), with the ``--learned`` changes; ``--observation`` is the view they
are fed (default: the one each agent was trained on).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dexgrip.agents import load_agent
from dexgrip.constants import SKILLS
from dexgrip.envs.observations import OPTION_VIEWS
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.hierarchy.options import skill_observation_mode
from dexgrip.training.config import PipelineConfig
from dexgrip.training.pipeline import load_run_config
from dexgrip.training.qualify import compare, trial_in_context
from dexgrip.training.run_folder import RunFolderError


def learned(skills_dir: Path, skill: str, cfg: PipelineConfig, view: str | None) -> Option:
    """``skill``'s learned option as the pipeline freezes it, fed ``view`` if given, else the
    view its agent was trained on."""
    agent = load_agent(skills_dir / f"{skill}.npz")
    view = view or skill_observation_mode(agent.observation_space)
    return Option(skill, agent, **cfg.learned_option_kwargs(skill, observation=view))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder with learned skills")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--explore", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=4242)
    parser.add_argument(
        "--learned",
        action="append",
        default=[],
        help="KEY=JSON: an Option field of the learned options (repeatable)",
    )
    parser.add_argument(
        "--only", action="append", choices=SKILLS, help="try only these skills (repeatable)"
    )
    parser.add_argument("--observation", choices=OPTION_VIEWS, help="the learned options' view")
    args = parser.parse_args()
    changes = {}
    for item in args.learned:
        key, _, value = item.partition("=")
        changes[key] = json.loads(value)
    skills_dir = args.run / "skills" if (args.run / "skills").is_dir() else args.run
    if not any(skills_dir.glob("*.npz")):
        parser.error(f"{skills_dir} holds no skill agents: give a run made with learned skills")
    try:
        cfg = load_run_config(args.run)
    except RunFolderError:  # a train-skill folder: its config.json is a skill's
        cfg = PipelineConfig()
    overrides = dict(cfg.option)

    hand = [hand_coded_option(s, **overrides) for s in SKILLS]
    print(
        f"| options | success | drops in {args.episodes} tasks | median low-level actions "
        "| runs of the skill | drops in its runs | low-level actions per run "
        "| paired difference | p fewer actions |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    gaits = None
    for name in ("gaits only", *(args.only or SKILLS)):
        options = [
            dataclasses.replace(learned(skills_dir, s, cfg, args.observation), **changes)
            if s == name
            else o
            for s, o in zip(SKILLS, hand, strict=True)
        ]
        trial = trial_in_context(
            OptionSet(options),
            args.episodes,
            seed=args.seed,
            explore=args.explore,
            env_kwargs=cfg.orient.margins(),
        )
        res = trial.episodes
        label, own = name, "| | | | | |"
        if gaits is None:
            gaits = trial
        else:
            label, k = f"learned `{name}`", SKILLS.index(name)
            runs, cmp = int(trial.runs[:, k].sum()), compare(trial, gaits, name)
            per_run = trial.actions[:, k].sum() / runs if runs else float("nan")
            own = (
                f"| {runs} | {int(trial.drops[:, k].sum())} | {per_run:.1f} "
                f"| {cmp.low_level_difference:+g} | {cmp.p_fewer_actions:.2f} |"
            )
        print(
            f"| {label} | {res.success.mean():.1%} | {int(res.drops.sum())} "
            f"| {np.median(res.low_level_actions):g} {own}",
            flush=True,
        )


if __name__ == "__main__":
    main()
