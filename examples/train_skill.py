"""Learn one skill with tabular Q(lambda) and evaluate its greedy policy.

python examples/train_skill.py --skill rotate_right --episodes 500
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass


@dataclass
class Args:
    skill: str = "rotate_right"
    """one of dexgrip.SKILLS"""
    episodes: int = 300
    """training episodes"""
    max_actions: int = 20000
    """online training actions at most (0 = episodes only)"""
    demo_episodes: int = 100
    """hand-coded rollouts that seed the table first (0 = learn from scratch)"""
    eval_episodes: int = 20
    """greedy evaluation episodes"""
    seed: int = 0
    """seed of the agent and the env"""
    out: str = "rotate_right.npz"
    """where to save the agent"""


def parse(cls: type) -> object:
    """A flag per dataclass field (``--max-actions``)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    for f in dataclasses.fields(cls):
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    return cls(**vars(p.parse_args()))


def main() -> None:
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_eval import evaluate_skill
    from dexgrip.training.skill_trainer import train_skill

    args = parse(Args)
    cfg = default_config(
        args.skill,
        episodes=args.episodes,
        max_actions=args.max_actions or None,
        demo_episodes=args.demo_episodes,
        seed=args.seed,
    )
    res = train_skill(args.skill, cfg)
    res.agent.save(args.out)
    m = evaluate_skill(
        args.skill,
        res.agent,
        args.eval_episodes,
        seed=args.seed + 10_000,
        max_steps=cfg.max_steps,
        observation=cfg.observation,
    )
    print(
        f"{args.skill}: {len(res.episodes)} episodes, {res.wall_seconds:.0f} s; greedy: success "
        f"{m.success_rate:.0%}, drops {m.drop_rate:.0%}, "
        f"{m.progress_per_action:.2f} {m.unit}/action"
    )
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
