"""Vectorised skill envs: one env against ``gym.make_vec`` in sync and async mode.

    python benchmarks/bench_vector.py [--actions 4000] [--skill rotate_right] [--envs 2,4]

Each variant plays ``--actions`` random actions in total (spread over its envs, autoreset on)
and reports actions per wall second over all envs, then the share of one env's step time spent
in ``mj_step`` (cProfile). A batched ``vector_entry_point`` would have to beat the async
wrapper: batching envs in one process can only save the time outside ``mj_step`` (the Python
bookkeeping), while async runs the envs' physics on separate cores.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import dexgrip  # noqa: F401  (registers the envs)


def single(skill: str, actions: int, seed: int) -> float:
    """Actions per second of one env stepped in a loop."""
    env = gym.make("dexgrip/Skill-v0", skill=skill)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in rng.integers(0, 49, actions):
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return actions / elapsed


def physics_share(skill: str, actions: int, seed: int) -> float:
    """Share of one env's step time spent inside ``mujoco.mj_step`` (cProfile)."""
    import cProfile
    import pstats

    env = gym.make("dexgrip/Skill-v0", skill=skill)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    profile = cProfile.Profile()
    profile.enable()
    for a in rng.integers(0, 49, actions):
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    profile.disable()
    env.close()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values())  # own time of every function
    physics = sum(
        v[2] for k, v in stats.items() if k[2] == "<built-in method mujoco._functions.mj_step>"
    )
    return physics / total


def vector(skill: str, actions: int, seed: int, n: int, mode: str) -> tuple[float, float]:
    """(actions per second over all envs, seconds to start the envs) of ``make_vec``."""
    t0 = time.perf_counter()
    envs = gym.make_vec("dexgrip/Skill-v0", num_envs=n, vectorization_mode=mode, skill=skill)
    envs.reset(seed=seed)
    started = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    steps = actions // n
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.integers(0, 49, n))
    elapsed = time.perf_counter() - start
    envs.close()
    return steps * n / elapsed, started


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--actions", type=int, default=4000, help="actions per variant")
    p.add_argument("--skill", default="rotate_right")
    p.add_argument("--envs", default="2,4", help="comma-separated numbers of envs")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"cores {os.cpu_count()}, load average before {os.getloadavg()[0]:.2f}")
    print("| variant | envs | actions/s (all envs) | vs one env | start s |")
    print("| --- | ---: | ---: | ---: | ---: |")
    base = single(args.skill, args.actions, args.seed)
    print(f"| one env | 1 | {base:.0f} | 1.00 | |", flush=True)
    for n in (int(x) for x in args.envs.split(",")):
        for mode in ("sync", "async"):
            rate, started = vector(args.skill, args.actions, args.seed, n, mode)
            print(f"| make_vec {mode} | {n} | {rate:.0f} | {rate / base:.2f} | {started:.1f} |")
    share = physics_share(args.skill, args.actions // 4, args.seed)
    print(
        f"one env's step time inside mj_step: {share:.0%} (the most batching could save: the rest)"
    )
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
