"""Benchmark of one full skill training run (prints figures; not a test).

    python benchmarks/bench_skill_training.py [--skill rotate_right] [--max-actions 20000]
        [--observation measured]

Trains ``--skill`` with :func:`dexgrip.training.skill_config.default_config` (hand-coded initial
policy, varied starts, ``--max-actions`` online training actions) and reports:

1. bytes of the Q table (``agent.memory_bytes()``, target < 50 MB) and visited states,
2. env + agent steps/s during training: all low-level actions of the run (demonstrations and
   online episodes; the actions that set up chained starts are extra env work, not counted),
3. for reference, the raw env step rate of the same skill under a constant action.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from dexgrip.envs.observations import AGENT_VIEWS
from dexgrip.envs.skill_env import SkillEnv
from dexgrip.training.skill_config import default_config
from dexgrip.training.skill_trainer import train_skill


def env_steps_per_s(skill: str, steps: int = 500) -> float:
    """Steps/s of ``SkillEnv`` alone under the pause action (no learning, no resets)."""
    env = SkillEnv(skill)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(48)
    dt = time.perf_counter() - t0
    env.close()
    return steps / dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skill", default="rotate_right", help="skill to train")
    parser.add_argument("--max-actions", type=int, default=20000, help="online actions")
    parser.add_argument("--observation", choices=AGENT_VIEWS, default=None, help="agent's view")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    args = parser.parse_args()
    over: dict = {"max_actions": args.max_actions, "seed": args.seed}
    if args.observation:
        over["observation"] = args.observation
    cfg = default_config(args.skill, **over)
    print(f"python {platform.python_version()}, numpy {np.__version__}, cpus {os.cpu_count()}")
    raw = env_steps_per_s(args.skill)
    res = train_skill(args.skill, cfg)
    mem = res.agent.memory_bytes()
    states = res.agent.table.n_rows
    print(f"skill {args.skill}, {cfg.algorithm}, observation {cfg.observation}")
    print(f"training wall time          {res.wall_seconds:10.1f} s")
    print(f"online episodes             {len(res.episodes):10d}")
    print(f"low-level actions           {res.env_steps:10d}")
    print(f"env + agent steps/s         {res.env_steps / res.wall_seconds:10.0f}")
    print(f"raw env steps/s (pause)     {raw:10.0f}")
    print(f"visited states              {states:10d}")
    print(f"table memory                {mem:10d} B = {mem / 2**20:.2f} MiB (target < 50 MB)")
    print(f"bytes per visited state     {mem / max(states, 1):10.0f}")


if __name__ == "__main__":
    main()
