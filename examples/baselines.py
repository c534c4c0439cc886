"""Deep-RL baselines beside the tabular agents: the same skill, budget and evaluation for all.

python examples/baselines.py --skills rotate_right --actions 20000 --seeds 0 --out baselines

Agents (``--agents``, comma-separated), and what each observes:

- ``random``: uniform random actions.
- ``gait``: the hand-coded gait (``dexgrip.envs.scripted``).
- ``tabular_paper``: Q-learning as in the paper (alpha 0.3, epsilon 0.1, gamma 0.9) on the
  measured levels: reward (1), the skill's own start, no shaping, no demonstrations.
- ``tabular_ours``: ``default_config(skill)``: Q(lambda) on measured + commanded levels, varied
  and task starts, shaping, gait demonstrations.
- ``dqn``: Stable-Baselines3 DQN on the training env of ``tabular_ours`` (no demonstrations),
  measured + commanded levels one-hot.
- ``ppo``: Stable-Baselines3 PPO on that env with the continuous observation (measured
  positions scaled to [-1, 1]; the env's continuous mode has no commanded levels).

Each learned agent gets ``--actions`` environment actions (low-level actions of its own
episodes; the actions that prepare chained and task starts are not counted, as in
``SkillResult.env_steps``; ``tabular_ours`` spends up to ``demo_episodes * max_steps`` of them
on its demonstrations). Every policy is then evaluated greedily with
``dexgrip.training.skill_eval.evaluate_skill`` from the starts of
``evaluation_starts(default_config)`` on ``--eval-episodes`` episodes from ``--eval-seed``.
Writes ``baselines.csv`` and ``baselines.json`` (one row per skill x agent x seed) and
``baselines.md`` (a Markdown table, means over the seeds) to ``--out``; rows already there from
a call with the same budget and evaluation are kept, not rerun.

Needs ``pip install "dexgrip[baselines]"`` (Stable-Baselines3 and PyTorch) for ``dqn``/``ppo``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

AGENTS = ("random", "gait", "tabular_paper", "tabular_ours", "dqn", "ppo")
#: DQN settings for budgets of 10^4-10^5 actions (SB3's defaults update the target network
#: every 10^4 steps and explore over the first 10%); PPO keeps SB3's defaults (a rollout of
#: 2048 actions, fewer when the whole budget is smaller).
DQN_KWARGS: dict[str, Any] = {
    "learning_starts": 1000,
    "buffer_size": 100_000,
    "target_update_interval": 500,
    "exploration_fraction": 0.2,
}


@dataclass
class Args:
    skills: str = "all"
    """comma-separated skill names, or 'all'"""
    agents: str = ",".join(AGENTS)
    """comma-separated agents (see the table above)"""
    actions: int = 20_000
    """environment actions per learned agent"""
    seeds: str = "0"
    """comma-separated training seeds"""
    eval_episodes: int = 30
    """greedy evaluation episodes per policy"""
    eval_seed: int = 123
    """seed of the evaluation starts"""
    threads: int = 1
    """PyTorch threads (the machine has 2 cores)"""
    out: str = "baselines"
    """output folder"""


def parse(cls: type) -> Any:
    """A flag per dataclass field (``--eval-episodes``)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    for f in dataclasses.fields(cls):
        p.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    return cls(**vars(p.parse_args()))


class SB3Policy:
    """A Stable-Baselines3 model behind the agents' ``act(obs, greedy)`` interface."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def act(self, obs: Any, greedy: bool = True) -> int:
        action, _ = self.model.predict(obs, deterministic=greedy)
        return int(action)


def paper_config(skill: str, seed: int) -> Any:
    """The paper's tabular agent (``dexgrip.experiments.fig5``'s Q-learning curve)."""
    from dexgrip.training.skill_config import SkillTrainingConfig

    return SkillTrainingConfig(
        algorithm="QLearning",
        alpha=0.3,
        gamma=0.9,
        epsilon=0.1,
        episodes=10**9,
        chain_prob=0.0,
        drop_penalty=0.0,
        pause_tiebreak=False,
        observation="measured",
        seed=seed,
    )


def train_tabular(skill: str, config: Any, actions: int) -> tuple[Any, int]:
    """Train until ``actions`` environment actions, demonstrations included, are spent (the
    online budget is ``actions`` less the most the demonstrations can take)."""
    from dataclasses import replace

    from dexgrip.training.skill_trainer import train_skill

    online = max(actions - config.demo_episodes * config.max_steps, 1)
    res = train_skill(skill, replace(config, episodes=10**9, max_actions=online))
    return res.agent, res.env_steps


def training_env(skill: str, observation: str, env_kwargs: dict[str, Any]) -> Any:
    """The training env of ``tabular_ours`` (starts and shaping of ``default_config``)."""
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_training_env import make_skill_env

    c = default_config(skill)
    return make_skill_env(
        skill,
        warmup_steps=c.warmup_steps,
        chain_prob=c.chain_prob,
        chain_steps=c.chain_steps,
        task_prob=c.task_prob,
        task_options=c.task_options,
        continue_prob=c.continue_prob,
        max_continues=c.max_continues,
        drop_penalty=c.drop_penalty,
        progress_clip=c.progress_clip,
        grasp_bonus=c.grasp_bonus,
        max_steps=c.max_steps,
        observation=observation,
        env_kwargs=env_kwargs,
    )


def train_sb3(skill: str, agent: str, seed: int, actions: int) -> tuple[Any, dict[str, Any]]:
    """DQN (discrete observation) or PPO (continuous), ``actions`` environment steps."""
    try:
        from stable_baselines3 import DQN, PPO
    except ImportError:
        raise SystemExit('dqn/ppo need: pip install "dexgrip[baselines]"') from None
    if agent == "dqn":
        observation, env_kwargs = "both", {}
        env = training_env(skill, observation, env_kwargs)
        model = DQN("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **DQN_KWARGS)
    else:
        observation, env_kwargs = "measured", {"obs_mode": "continuous"}
        env = training_env(skill, observation, env_kwargs)
        n_steps = min(2048, max(64, actions))  # SB3's default rollout, shorter for tiny budgets
        model = PPO("MlpPolicy", env, seed=seed, verbose=0, device="cpu", n_steps=n_steps)
    try:
        model.learn(total_timesteps=actions)
    finally:
        env.close()
    return SB3Policy(model), {"observation": observation, "env_kwargs": env_kwargs}


def run_one(skill: str, agent: str, seed: int, args: Args) -> dict[str, Any]:
    """Train (if learned) and evaluate one agent; its row."""
    from dexgrip.envs.scripted import HandCodedSkill
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_eval import RandomPolicy, evaluate_skill, evaluation_starts

    t0 = time.perf_counter()
    trained = 0
    view: dict[str, Any] = {"observation": "measured", "env_kwargs": {}}
    if agent == "random":
        policy: Any = RandomPolicy(seed)
    elif agent == "gait":
        policy = HandCodedSkill(skill)
    elif agent == "tabular_paper":
        policy, trained = train_tabular(skill, paper_config(skill, seed), args.actions)
    elif agent == "tabular_ours":
        cfg = default_config(skill, seed=seed)
        policy, trained = train_tabular(skill, cfg, args.actions)
        view["observation"] = cfg.observation
    else:
        policy, view = train_sb3(skill, agent, seed, args.actions)
        trained = args.actions
    train_s = time.perf_counter() - t0
    starts = {**evaluation_starts(default_config(skill)), "observation": view["observation"]}
    m = evaluate_skill(
        skill,
        policy,
        args.eval_episodes,
        seed=args.eval_seed,
        env_kwargs=view["env_kwargs"],
        **starts,
    )
    return {
        "skill": skill,
        "agent": agent,
        "seed": seed,
        "train_actions": trained,
        "train_wall_s": round(train_s, 1),
        "eval_wall_s": round(time.perf_counter() - t0 - train_s, 1),
        "load_1min": round(os.getloadavg()[0], 2),
        **m.to_dict(),
    }


def earlier_rows(out: Path, args: Args) -> list[dict[str, Any]]:
    """Rows of an earlier call with the same budget and evaluation (they are not rerun)."""
    import json

    path = out / "baselines.json"
    if not path.is_file():
        return []
    data = json.loads(path.read_text(encoding="utf-8"))
    same = ("actions", "eval_episodes", "eval_seed")
    if any(data["args"][k] != getattr(args, k) for k in same):
        raise SystemExit(f"{path} has another --actions/--eval-episodes/--eval-seed; use --out")
    return list(data["rows"])


def write(out: Path, args: Args, rows: list[dict[str, Any]]) -> None:
    """``baselines.csv``, ``baselines.json`` and ``baselines.md`` in ``out`` (after every row)."""
    from dexgrip._atomic import atomic_write_csv, atomic_write_json, atomic_write_text

    atomic_write_csv(out / "baselines.csv", list(rows[0]), [list(r.values()) for r in rows])
    atomic_write_json(out / "baselines.json", {"args": dataclasses.asdict(args), "rows": rows})
    atomic_write_text(out / "baselines.md", markdown(rows))


COLUMNS = (
    "| skill | agent | seeds | train actions | progress / action | drops | success | "
    "actions to goal | actions / episode | train s | eval s | load |"
)


def markdown(rows: list[dict[str, Any]]) -> str:
    """One table row per skill x agent: means over its seeds (train actions: the most)."""
    import numpy as np

    lines = [COLUMNS, "| --- | --- | ---: " + "| ---: " * 9 + "|"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["skill"], r["agent"]), []).append(r)
    for (skill, agent), rs in groups.items():

        def mean(key: str, rs: list[dict[str, Any]] = rs) -> float:
            values = [r[key] for r in rs if r[key] is not None]
            return float(np.mean(values)) if values else float("nan")

        trained = max(r["train_actions"] for r in rs)
        lines.append(
            f"| `{skill}` | {agent} | {len(rs)} | {trained or '-'} | "
            f"{mean('progress_per_action'):.2f} {rs[0]['unit']} | {mean('drop_rate'):.2f} | "
            f"{mean('success_rate'):.2f} | {mean('actions_to_goal'):.1f} | "
            f"{mean('mean_length'):.1f} | {mean('train_wall_s'):.0f} | "
            f"{mean('eval_wall_s'):.0f} | {mean('load_1min'):.1f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    from dexgrip.constants import SKILLS

    args = parse(Args)
    skills = list(SKILLS) if args.skills == "all" else args.skills.split(",")
    agents = args.agents.split(",")
    unknown = sorted(set(agents) - set(AGENTS))
    if unknown:
        raise SystemExit(f"unknown agents {unknown}; choose from {', '.join(AGENTS)}")
    if {"dqn", "ppo"} & set(agents):
        import torch

        torch.set_num_threads(args.threads)
    seeds = [int(s) for s in args.seeds.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = earlier_rows(out, args)
    done = {(r["skill"], r["agent"], r["seed"]) for r in rows}
    for skill in skills:
        for agent in agents:
            for seed in seeds if agent not in ("random", "gait") else seeds[:1]:
                if (skill, agent, seed) in done:
                    continue
                row = run_one(skill, agent, seed, args)
                rows.append(row)
                print(
                    f"{skill:13s} {agent:14s} seed {seed}: {row['progress_per_action']:6.2f} "
                    f"{row['unit']}/action, drops {row['drop_rate']:.2f}, success "
                    f"{row['success_rate']:.2f}, to goal {row['actions_to_goal']:.0f}, "
                    f"{row['train_actions']} actions in {row['train_wall_s']:.0f} s",
                    flush=True,
                )
                write(out, args, rows)
    if rows:
        write(out, args, rows)  # the table also when every row was there already


if __name__ == "__main__":
    main()
