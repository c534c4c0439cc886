"""Skills trained by ``dexgrip train-skill`` against their gaits on the same evaluation starts.

python tools/skills_vs_gaits.py FOLDER [FOLDER ...]

For every ``SKILL.json`` in each folder (one folder per seed, as ``dexgrip train-skill SKILL
--out FOLDER`` writes them), the hand-coded gait is evaluated with
``dexgrip.training.skill_eval.evaluate_skill`` on the starts the skill's own evaluation used
(its config's seed plus ``EVAL_SEED_OFFSET``, its episode count and task starts), as the
pipeline's skill records do. Prints a Markdown table: progress per action of the skill and of
the gait with their ratio, drops and success. Without demonstrations
(``--set demo_episodes=0``) this is issue 20's from-scratch comparison.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexgrip.constants import SKILLS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.training.skill_eval import EVAL_SEED_OFFSET, evaluate_skill


def gait_metrics(skill: str, record: dict) -> dict:
    """The gait's metrics on the starts of ``record``'s evaluation (a ``SKILL.json``)."""
    config, metrics = record["config"], record["metrics"]
    starts = {key: config[key] for key in ("max_steps", "task_prob", "task_options")}
    gait = HandCodedSkill(skill)
    seed = config["seed"] + EVAL_SEED_OFFSET
    return evaluate_skill(
        skill, gait, metrics["episodes"], seed=seed, observation="measured", **starts
    ).to_dict()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    args = parser.parse_args()
    print(
        "| skill | seed | progress per action skill / gait | ratio | drops skill / gait "
        "| success skill / gait |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for skill in SKILLS:
        for folder in args.folders:
            path = folder / f"{skill}.json"
            if not path.is_file():
                continue
            record = json.loads(path.read_text())
            m, g = record["metrics"], gait_metrics(skill, record)
            ratio = m["progress_per_action"] / g["progress_per_action"]
            print(
                f"| `{skill}` | {record['config']['seed']} | {m['progress_per_action']:.2f} / "
                f"{g['progress_per_action']:.2f} {m['unit']} | {ratio:.2f} | "
                f"{m['drop_rate']:.0%} / {g['drop_rate']:.0%} | "
                f"{m['success_rate']:.0%} / {g['success_rate']:.0%} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
