"""One learned skill of a run qualified alone, the seven others their gaits, as the run's own
qualification would judge it were it the first learned option tried.

    python tools/qualify_alone.py RUN SKILL [--workers 2]

``RUN``: a run folder with learned skills (its ``skills/`` and config). The option is frozen
as the pipeline freezes it (``dexgrip.training.freezing.learned_option``) and judged by
``dexgrip.training.freezing.qualify_as_configured``, the run's qualification settings: its
episodes and confirming episodes, its seed (``run.seed`` + ``QUALIFY_SEED_OFFSET``), and
drawn grippers where ``randomize.qualify`` is on. The skill's own screen
(``screen_skill``) is not applied. Prints the verdict and a Markdown row per stage, as
``tools/run_skills_table.py`` prints a run's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OptionSet, hand_coded_option
from dexgrip.training.freezing import learned_option, qualify_as_configured
from dexgrip.training.pipeline import load_run_config
from dexgrip.training.run_folder import RunFolderError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder with learned skills")
    parser.add_argument("skill", choices=SKILLS)
    parser.add_argument("--workers", type=int, default=2, help="processes that run the tasks")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers {args.workers} must be >= 1")
    if not (args.run / "skills" / f"{args.skill}.npz").is_file():
        parser.error(
            f"{args.run}/skills/{args.skill}.npz is missing: give a run with learned skills"
        )
    try:
        cfg = load_run_config(args.run)
    except RunFolderError as exc:
        parser.error(f"{exc} (give a folder that dexgrip run made)")
    if cfg.qualify_episodes < 1:
        parser.error(
            f"{args.run} qualifies in {cfg.qualify_episodes} tasks: give a run whose "
            "run.qualify_episodes is at least 1"
        )
    options = [
        learned_option(args.run / "skills", s, cfg)
        if s == args.skill
        else hand_coded_option(s, **cfg.option)
        for s in SKILLS
    ]
    _, report = qualify_as_configured(OptionSet(options), cfg, workers=args.workers)
    (verdict,) = report
    print(f"{args.skill}: {'kept' if verdict.kept_learned else 'not kept'} ({verdict.reason})")
    print(
        "| world | tasks | runs learned / gait | drops learned / gait | success learned / gait "
        "| median low-level learned / gait | p learned worse (drops, actions, success) "
        "| p learned better (drops, actions, success) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for c in verdict.stages:
        print(
            f"| {c.world} | {c.tasks} | {c.learned_runs} / {c.hand_runs} "
            f"| {c.learned_drops} / {c.hand_drops} "
            f"| {c.learned_success:.1%} / {c.hand_success:.1%} "
            f"| {c.learned_low_level:g} / {c.hand_low_level:g} "
            f"| {c.p_more_drops:.2f}, {c.p_more_actions:.2f}, {c.p_less_success:.2f} "
            f"| {c.p_fewer_drops:.2f}, {c.p_fewer_actions:.2f}, {c.p_more_success:.2f} |"
        )


if __name__ == "__main__":
    main()
