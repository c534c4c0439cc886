"""The largest torque each actor kind exerts in the task, against its force limit.

python tools/peak_torques.py [--tasks 10] [--seed 0]

Runs the hand-coded high level over the gaits on the nominal gripper (``dexgrip/Orient-v0``,
ideal sensors) and records ``|actuator_force|`` at every physics step (MuJoCo's control
callback). The randomisation's
``actuator_force`` range scales ``actuator_forcerange``; it can change the physics only where
a torque comes near the limit.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.constants import ACTOR_KINDS, ACTOR_NAMES
from dexgrip.hierarchy.rule import QuadrantRulePolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = gym.make("dexgrip/Orient-v0")
    model = env.unwrapped.backend.model
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in ACTOR_NAMES]
    peak = np.zeros(len(ids))

    def record(m: mujoco.MjModel, d: mujoco.MjData) -> None:  # at every physics step
        np.maximum(peak, np.abs(d.actuator_force[ids]), out=peak)

    mujoco.set_mjcb_control(record)
    policy = QuadrantRulePolicy()
    for task in range(args.tasks):
        obs, _ = env.reset(seed=args.seed + task)
        for _ in range(50):
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            if terminated or truncated:
                break
    mujoco.set_mjcb_control(None)
    limit = model.actuator_forcerange[ids][:, 1]
    print(f"{'actor':>8} {'peak N m':>9} {'limit N m':>9} {'peak / limit':>12}")
    for k, kind in enumerate(ACTOR_KINDS):
        p, lim = peak[k :: len(ACTOR_KINDS)].max(), limit[k :: len(ACTOR_KINDS)].min()
        print(f"{kind:>8} {p:>9.3f} {lim:>9.3f} {p / lim:>12.2f}")
    env.close()


if __name__ == "__main__":
    main()
