"""How often a drop follows each reading of the ball's sensors, to place the ``sensed`` bins.

python tools/sensor_danger.py SKILL [--actions 3000] [--random 0.3] [--seed 0]

Plays ``SKILL``'s gait on ``dexgrip/Skill-v0`` with a ``--random`` share of uniformly random
actions for ``--actions`` actions (the unfinished last episode left out). For the IR lift
(``info["lift"]``, m) and the IMU rate (norm of ``info["gyro"]``, rad/s) before each action,
split at their quantiles (0, 20, 40, 60, 80, 90, 95, 100%), it prints the share of steps
followed by a drop within three actions (that one and the next two).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.constants import SEED_BOUND
from dexgrip.envs.scripted import HandCodedSkill

QUANTILES = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 1.0)
HORIZON = 3  # actions


def play(skill: str, actions: int, random_share: float, seed: int) -> np.ndarray:
    """Rows ``(lift m, rate rad/s, drop within HORIZON actions)``, one per action."""
    env = gym.make("dexgrip/Skill-v0", skill=skill)
    gait, rng = HandCodedSkill(skill), np.random.default_rng(seed)
    episodes, steps, done = [], [], 0
    obs, info = env.reset(seed=int(rng.integers(SEED_BOUND)))
    gait.reset()
    while done < actions:
        action = int(rng.integers(49)) if rng.random() < random_share else gait.act(obs)
        before = (info["lift"], float(np.linalg.norm(info["gyro"])))
        obs, _, terminated, truncated, info = env.step(action)
        steps.append((*before, float(info["dropped"])))
        done += 1
        if terminated or truncated:
            arr = np.array(steps)
            soon = [arr[k : k + HORIZON, 2].max() for k in range(len(arr))]
            episodes.append(np.column_stack([arr[:, :2], soon]))
            obs, info = env.reset(seed=int(rng.integers(SEED_BOUND)))
            gait.reset()
            steps = []
    env.close()
    return np.concatenate(episodes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("skill")
    parser.add_argument("--actions", type=int, default=3000)
    parser.add_argument("--random", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = play(args.skill, args.actions, args.random, args.seed)
    print(f"{args.skill}: {len(rows)} actions, a drop within {HORIZON}: {rows[:, 2].mean():.1%}")
    for name, col in (("lift m", 0), ("rate rad/s", 1)):
        edges = np.quantile(rows[:, col], QUANTILES)
        bins = np.clip(np.searchsorted(edges, rows[:, col], side="right") - 1, 0, len(edges) - 2)
        cells = [  # tied quantiles leave a bin empty: it is not printed
            f"[{edges[i]:.3g}, {edges[i + 1]:.3g}): {rows[bins == i, 2].mean():.0%}"
            for i in range(len(edges) - 1)
            if (bins == i).any()
        ]
        print(f"{name}: " + "  ".join(cells))


if __name__ == "__main__":
    main()
