"""Whether a greedy table over the paper's states can hold each hand-coded gait.

python tools/gait_aliasing.py [--episodes 5] [--steps 40]

Plays each gait ``--episodes`` x ``--steps`` actions from its start (seeds 0, 1, ...) and, for
two views of the state (the levels nearest the measured actor positions, as in the paper, and
the commanded levels), prints the states visited and the conflicts: steps at which the gait's
action differs from the one it took at the first visit of the same state. A view with
conflicts cannot represent the gait as a greedy policy.
"""

from __future__ import annotations

import argparse

from dexgrip.constants import SKILLS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SkillEnv

VIEWS = ("measured", "commanded")


def aliasing(skill: str, episodes: int, steps: int) -> dict[str, tuple[int, int]]:
    """View -> (states visited, conflicts) of ``skill``'s gait."""
    env, gait = SkillEnv(skill), HandCodedSkill(skill)
    first: dict[str, dict[tuple[int, ...], int]] = {v: {} for v in VIEWS}
    conflicts = dict.fromkeys(VIEWS, 0)
    for ep in range(episodes):
        obs, info = env.reset(seed=ep)
        gait.reset()
        for _ in range(steps):
            action = gait.act(obs)
            for view, state in zip(VIEWS, (obs, info["levels"]), strict=True):
                seen = first[view].setdefault(tuple(int(x) for x in state), action)
                conflicts[view] += seen != action
            obs, _, terminated, _, info = env.step(action)
            if terminated:
                break
    env.close()
    return {v: (len(first[v]), conflicts[v]) for v in VIEWS}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--steps", type=int, default=40)
    args = p.parse_args()
    print("| skill | measured: states / conflicts | commanded: states / conflicts |")
    print("| --- | --- | --- |")
    for skill in SKILLS:
        res = aliasing(skill, args.episodes, args.steps)
        cells = " | ".join(f"{res[v][0]} / {res[v][1]}" for v in VIEWS)
        print(f"| `{skill}` | {cells} |")


if __name__ == "__main__":
    main()
