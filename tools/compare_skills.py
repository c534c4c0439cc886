"""Learned skills of a run folder against the hand-coded gaits, on the same evaluation starts.

python tools/compare_skills.py RUN [--episodes 40]

For each skill in ``RUN/skills`` (a ``dexgrip run`` with learned skills) both policies run
``evaluate_skill`` from its varied evaluation starts (random warm-up levels, chained starts;
``evaluate_skill``'s defaults, as in the run's own evaluation), and task starts at the rate
the skill trained with (``task_prob``), with the seed and episode length the run used. Prints a
Markdown table: success, drops, progress per action (deg, or mm for lift/lower) and the
paper's reward per step, each as learned / gait. These are the skills' own starts, not the
high-level task (``options/qualification.json`` and ``tools/skills_in_context.py`` compare
the two inside the task).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexgrip.agents import load_agent
from dexgrip.constants import SKILLS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.training.pipeline import EVAL_SEED_OFFSET
from dexgrip.training.skill_config import SkillTrainingConfig
from dexgrip.training.skill_eval import evaluate_skill, evaluation_starts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder with learned skills")
    parser.add_argument("--episodes", type=int, default=40)
    args = parser.parse_args()
    skills_dir = args.run / "skills"
    if not skills_dir.is_dir():
        parser.error(f"{skills_dir} does not exist: give a run made with learned skills")
    print("| skill | success | drops | progress / action | reward / step |")
    print("| --- | --- | --- | --- | --- |")
    for skill in SKILLS:
        record = json.loads((skills_dir / f"{skill}.json").read_text())
        cfg = SkillTrainingConfig.from_dict(record["config"])  # older runs: no task starts
        agent = load_agent(skills_dir / f"{skill}.npz")
        kwargs = {**evaluation_starts(cfg), "seed": cfg.seed + EVAL_SEED_OFFSET}
        learned = evaluate_skill(skill, agent, args.episodes, **kwargs)
        kwargs["observation"] = "measured"
        gait = evaluate_skill(skill, HandCodedSkill(skill), args.episodes, **kwargs)
        print(
            f"| `{skill}` | {learned.success_rate:.0%} / {gait.success_rate:.0%} "
            f"| {learned.drop_rate:.0%} / {gait.drop_rate:.0%} "
            f"| {learned.progress_per_action:.2f} / {gait.progress_per_action:.2f} "
            f"| {learned.reward_per_step:.2f} / {gait.reward_per_step:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
