"""Each learned skill of a run folder inside the high-level task, among the hand-coded gaits.

python tools/skills_in_context.py RUN [--episodes 60] [--explore 0.3] [--seed 4242]
                                 [--learned home_at_end=false ...] [--only SKILL ...]
                                 [--observation VIEW] [--gait-stops] [--workers 1]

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
stop_at_home=true``), with the ``--learned`` changes; ``--gait-stops`` gives each learned
option the termination of its skill's hand-coded option instead (``GAIT_STOPS``, before the
``--learned`` changes); ``--observation`` is the view they
are fed (default: the one each agent was trained on). The tasks run in ``--workers``
processes, and a task in which the gaits' trial never ran the skill's gait is taken from that
trial (``dexgrip.training.qualify.TrialRun``): the figures are the same for any number of
workers and the same as running every task.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dexgrip.agents import load_agent
from dexgrip.cli._common import skill_record
from dexgrip.constants import SKILLS
from dexgrip.envs.observations import OPTION_VIEWS
from dexgrip.hierarchy import Option, OptionSet, hand_coded_option
from dexgrip.hierarchy.options import agent_view
from dexgrip.training.config import PipelineConfig
from dexgrip.training.pipeline import load_run_config
from dexgrip.training.qualify import Trial, TrialRun, compare, starts_alike
from dexgrip.training.run_folder import RunFolderError
from dexgrip.training.tasks import task_pool

#: The :class:`Option` fields of a hand-coded option that ``--gait-stops`` copies.
GAIT_STOPS = (
    "max_steps",
    "min_steps",
    "until_state_change",
    "quantum",
    "stop_at_home",
    "home_at_end",
    "stop_on_top",
    "stop_beside_top",
)


def learned(skills_dir: Path, skill: str, cfg: PipelineConfig, view: str | None) -> Option:
    """``skill``'s learned option as the pipeline freezes it, fed ``view`` if given, else the
    view its agent was trained on (``agent_view``: its label, else its record, ``SKILL.json`` or
    the folder's ``config.json``, else its space)."""
    path = skills_dir / f"{skill}.npz"
    agent = load_agent(path)
    found = skill_record(path)
    recorded = str(found[1]["config"]["observation"]) if found is not None else None
    view = view or agent_view(agent, recorded)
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
    parser.add_argument("--workers", type=int, default=1, help="processes that run the tasks")
    parser.add_argument(
        "--gait-stops", action="store_true", help="learned options end as their gaits do"
    )
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers {args.workers} must be >= 1")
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
    print(
        f"| options | success | drops in {args.episodes} tasks | median low-level actions "
        "| runs of the skill | drops in its runs | low-level actions per run "
        "| paired difference | p fewer actions |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print_rows(args, cfg, skills_dir, changes)


def print_rows(
    args: argparse.Namespace, cfg: PipelineConfig, skills_dir: Path, changes: dict
) -> None:
    """The gaits' trial, then one trial per skill with its learned option swapped in."""
    hand = [hand_coded_option(s, **cfg.option) for s in SKILLS]
    with task_pool(args.workers) as pool:

        def trial(
            options: list[Option], base: TrialRun | None = None, at: int | None = None
        ) -> TrialRun:
            return TrialRun(
                OptionSet(options),
                seed=args.seed,
                explore=args.explore,
                env_kwargs=cfg.orient.margins(),
                pool=pool,
                workers=args.workers,
                base=base,
                differs_at=at,
            )

        gaits = trial(hand)
        row("gaits only", gaits.extend(args.episodes), None)
        for name in args.only or SKILLS:
            k = SKILLS.index(name)
            option = learned(skills_dir, name, cfg, args.observation)
            if args.gait_stops:
                stops = {f: getattr(hand[k], f) for f in GAIT_STOPS}
                option = dataclasses.replace(option, **stops)
            option = dataclasses.replace(option, **changes)
            options = [option if s == name else o for s, o in zip(SKILLS, hand, strict=True)]
            shares = starts_alike(option, hand[k])
            run = trial(options, gaits, k) if shares else trial(options)
            row(name, run.extend(args.episodes), gaits.trial())


def row(name: str, trial: Trial, gaits: Trial | None) -> None:
    """Print one line of the table: ``trial`` (``name`` swapped in) against ``gaits``, or the
    gaits alone where ``gaits`` is None."""
    res = trial.episodes
    label, own = name, "| | | | | |"
    if gaits is not None:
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
