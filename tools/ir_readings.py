"""What the IR sensor reads in a scene: in the hand, out of it, and under the hand-coded gaits.

python tools/ir_readings.py [--scene top_mounted] [--episodes 60] [--steps 40] [--seed 0]

Plays uniformly random actions from the ``grasp`` posture with the env's drop test switched
off (thresholds that never fire) and sorts every reading by the simulator's truth: in the hand
(the ball's centre above ``--hand-z``, m in the world) or out of it. Prints the quantiles
of both, then each gait's turn per action and drops under the scene's own thresholds
(``dexgrip.constants.IR_READINGS``). A scene's thresholds lie between the two sets.
"""

from __future__ import annotations

import argparse

import numpy as np

from dexgrip.constants import IR_READINGS, SKILLS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SkillEnv

QUANTILES = (0.0, 0.01, 0.5, 0.99, 0.999, 1.0)


def random_readings(scene: str, episodes: int, steps: int, seed: int, hand_z: float) -> tuple:
    """IR readings (m) under random actions, split into (in the hand, out of the hand)."""
    ir = IR_READINGS[scene]
    never = {"lift_height": 0.005, "bottom_height": 0.001, "max_height": 0.5}
    if ir.lift_sign < 0:
        never = {"lift_height": 0.45, "bottom_height": 0.5, "max_height": 0.0}
    env = SkillEnv("rotate_right", scene=scene, drop_margin=0.0, **never)
    rng = np.random.default_rng(seed)
    inside, outside = [], []
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        for _ in range(steps):
            env.step(int(rng.integers(env.action_space.n)))
            truth = env.backend.ground_truth()
            held = truth.ball_position[2] > hand_z
            (inside if held else outside).append(env.backend.read().ball_height)
    env.close()
    return np.array(inside), np.array(outside)


def gait_rates(scene: str, episodes: int, steps: int) -> None:
    """Each gait's mean turn per action (deg) and its drops under the scene's thresholds."""
    for skill in SKILLS:
        env, gait = SkillEnv(skill, scene=scene), HandCodedSkill(skill)
        turned, actions, drops = 0.0, 0, 0
        for ep in range(episodes):
            obs, _ = env.reset(seed=ep)
            gait.reset()
            for _ in range(steps):
                obs, _, term, _, info = env.step(gait.act(obs))
                turned, actions = turned + info["angle_change"], actions + 1
                if term:
                    drops += bool(info["dropped"])
                    break
        env.close()
        print(f"  {skill:13s} {turned / actions:6.2f} deg/action  drops {drops}/{episodes}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="top_mounted", choices=sorted(IR_READINGS))
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hand-z", type=float, default=None, help="m; default by scene")
    args = p.parse_args()
    hand_z = args.hand_z if args.hand_z is not None else (0.2 if args.scene != "upright" else 0.118)
    inside, outside = random_readings(args.scene, args.episodes, args.steps, args.seed, hand_z)
    print(f"{args.scene}: {IR_READINGS[args.scene]}")
    print("quantiles", QUANTILES)
    for name, values in (("in the hand", inside), ("out of it", outside)):
        q = " ".join(f"{v:.4f}" for v in np.quantile(values, QUANTILES)) if len(values) else "-"
        print(f"  {name:12s} n={len(values):5d}  {q}")
    print(f"gaits, {min(args.episodes, 5)} episodes of {args.steps} actions:")
    gait_rates(args.scene, min(args.episodes, 5), args.steps)


if __name__ == "__main__":
    main()
