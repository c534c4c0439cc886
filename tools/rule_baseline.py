"""The hand-coded high level over the hand-coded options: where an episode's actions go.

python tools/rule_baseline.py [--starts 200] [--first-seed 10000] [--quadrant-margin 0] [--margin 5]

Runs ``QuadrantRulePolicy`` on ``OrientEnv.reset(seed=k)`` for ``--starts`` seeds from
``--first-seed`` and prints success, drops, the median and mean low-level and high-level actions,
the low-level actions per skill, and how often a tilt gait starts after another skill (the
first cycle of such a start turns the ball little: ``tools/measure_gaits.py --cycles``).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OrientEnv
from dexgrip.hierarchy.rule import QuadrantRulePolicy

TILTS = {1, 2, 3, 4}


def _after(previous: int | None) -> str:
    if previous is None:
        return "at the start"
    if previous in TILTS:
        return "after another tilt"
    return "after the lift" if previous == 0 else f"after {SKILLS[previous]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=10000)
    parser.add_argument("--quadrant-margin", type=float, default=0.0, help="deg")
    parser.add_argument("--margin", type=float, default=5.0, help="deg")
    args = parser.parse_args()
    env = OrientEnv(margin=args.margin, quadrant_margin=args.quadrant_margin)
    policy = QuadrantRulePolicy()
    low, high, successes, drops = [], [], 0, 0
    per_skill: Counter[str] = Counter()
    tilt_starts: Counter[str] = Counter()
    for seed in range(args.first_seed, args.first_seed + args.starts):
        obs, info = env.reset(seed=seed)
        done, previous, actions = False, None, 0
        while not done and actions < 50:
            action = policy.act(obs)
            obs, _, done, _, info = env.step(action)
            actions += 1
            per_skill[SKILLS[action]] += info["duration"]
            if action in TILTS and previous != action:
                tilt_starts[_after(previous)] += 1
            previous = action
        low.append(info["low_level_steps"])
        high.append(actions)
        successes += int(info["success"])
        drops += info["drops"]
    env.close()
    n = args.starts
    print(
        f"{n} starts: success {successes}/{n}, drops {drops}, low-level median "
        f"{np.median(low):g} (mean {np.mean(low):.1f}), high-level median {np.median(high):g}"
    )
    print("low-level actions per episode:", {k: round(v / n, 1) for k, v in per_skill.items()})
    print("tilt gait starts per episode:", {k: round(v / n, 2) for k, v in tilt_starts.items()})


if __name__ == "__main__":
    main()
