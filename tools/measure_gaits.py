"""Print degrees (or mm) per action of every hand-coded skill on the default model.

python tools/measure_gaits.py [--steps 100] [--seed 0]
python tools/measure_gaits.py --cycles [--starts 20]   # cycle by cycle, after each skill

``--cycles`` shows the spin-up of the gaits: the degrees each cycle of a tilt or twist gait turns
the ball about its axis (median over random orientations), when the gait starts from the grasp,
right after the lift, or after three cycles of another gait (as when the high level switches).
"""

from __future__ import annotations

import argparse

import numpy as np

import dexgrip
from dexgrip.backends import MujocoBackend
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.rotations import quat_to_matrix, random_quat

TILT_START = {
    "rotate_x_pos": (0.0, 1.0, 0.0),
    "rotate_y_pos": (-1.0, 0.0, 0.0),
    "rotate_x_neg": (0.0, -1.0, 0.0),
    "rotate_y_neg": (1.0, 0.0, 0.0),
}


def logo_towards(direction: tuple[float, float, float]) -> np.ndarray:
    axis = np.cross([0.0, 0.0, 1.0], direction)
    axis /= np.linalg.norm(axis)
    return np.concatenate(([np.cos(np.pi / 4)], np.sin(np.pi / 4) * axis))


def play(env: SkillEnv, skill: str, steps: int) -> list[float]:
    """Play ``steps`` actions of the gait of ``skill`` on ``env``; degrees turned per action."""
    policy = HandCodedSkill(skill)
    return [env.step(policy.act())[4]["angle_change"] for _ in range(steps)]


def cycle_table(starts: int, cycles: int = 4) -> None:
    """Degrees per cycle of each tilt and twist gait after each way of starting it."""
    backend = MujocoBackend()
    envs = {s: SkillEnv(s, backend=backend) for s in dexgrip.SKILLS}
    rng = np.random.default_rng(0)
    quats = [random_quat(rng) for _ in range(starts)]
    befores = ("grasp", "lift", "rotate_x_pos", "rotate_y_neg", "rotate_left")
    header = " ".join(f"{'cycle ' + str(c + 1):>8}" for c in range(cycles))
    print(f"{'gait':<13} {'after':<13} {header}")
    for skill in dexgrip.SKILLS[1:7]:
        n = len(HandCodedSkill(skill).script.cycle)
        for before in befores:
            if before == skill:
                continue
            per_cycle = []
            for k, quat in enumerate(quats):
                start = "rest" if before == "lift" else "grasp"
                envs[before if before != "grasp" else skill].reset(
                    seed=k, options={"start": start, "ball_quat": quat}
                )
                if before == "lift":
                    play(envs["lift"], "lift", len(HandCodedSkill("lift").script.prefix))
                elif before != "grasp":
                    play(envs[before], before, 3 * len(HandCodedSkill(before).script.cycle))
                env = envs[skill]
                env.continue_episode()
                turned = play(env, skill, cycles * n)
                per_cycle.append([sum(turned[c * n : (c + 1) * n]) for c in range(cycles)])
            row = np.median(np.array(per_cycle), axis=0)
            print(f"{skill:<13} {before:<13} " + " ".join(f"{v:>8.1f}" for v in row))
    backend.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cycles", action="store_true", help="cycle by cycle, after each skill")
    parser.add_argument("--starts", type=int, default=20, help="orientations for --cycles")
    args = parser.parse_args()
    if args.cycles:
        cycle_table(args.starts)
        return
    print(
        f"{'skill':<13} {'actions':>7} {'turned deg':>10} {'deg/act':>7} {'max logo elev':>13} "
        f"{'min..max height mm':>19} {'dropped':>7}"
    )
    for skill in dexgrip.SKILLS:
        env = SkillEnv(skill)
        policy = HandCodedSkill(skill)
        options = {"ball_quat": logo_towards(TILT_START[skill])} if skill in TILT_START else None
        obs, info = env.reset(seed=args.seed, options=options)
        policy.reset()
        turned, heights, elev, dropped = 0.0, [info["height"]], [], False
        for _ in range(args.steps):
            obs, _, term, _, info = env.step(policy.act(obs))
            turned += info["angle_change"]
            heights.append(info["height"])
            elev.append(np.degrees(np.arcsin(quat_to_matrix(info["ball_quat"])[2, 2])))
            dropped |= info["dropped"]
            if term:
                break
        env.close()
        n = len(heights) - 1
        print(
            f"{skill:<13} {n:>7} {turned:>10.1f} {turned / n:>7.2f} {max(elev):>13.1f} "
            f"{min(heights) * 1e3:>9.1f}..{max(heights) * 1e3:<9.1f} {dropped!s:>7}"
        )


if __name__ == "__main__":
    main()
