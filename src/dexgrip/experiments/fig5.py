"""Fig. 5 of the paper: tabular TD agents with different parameters on the z-rotation skill.

``dexgrip reproduce fig5 [--out OUT_DIR] [--episodes 500] [--seeds 0-4] [--quick]``.

Every agent learns ``rotate_right`` with the paper's reward (1) from the ``grasp`` start (no
shaping, the measured 5^12 levels as state, constant alpha and epsilon) once per seed and per
variant (:mod:`dexgrip.experiments.seeded`):

- ``scratch``: an empty table (the paper's setting);
- ``warm``: the table first seeded from :data:`DEMO_EPISODES` rollouts of the hand-coded gait
  (:func:`dexgrip.training.demonstrations.seed_from_demonstrations`, the skill trainer's
  demonstration seeding); these rollouts come before the budget and are not on the curve.

A seed fixes the agent's and the env's random streams; both variants of a seed see the same
start stream. The metric is reward per step = return / length, averaged over blocks of 25
episodes. Writes ``fig5.csv`` (every seed's curve, one row per agent, variant, seed and
block), ``fig5.png`` (mean and 95% band per agent, one panel per variant) and ``fig5.md``
(the summary table of :func:`dexgrip.experiments.band_report.summary_table`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexgrip.agents import AGENTS, TabularAgent
from dexgrip.experiments.band_report import write_report
from dexgrip.experiments.seeded import (
    CURVE_COLUMNS,
    VARIANTS,
    seeded_curve_rows,
    write_curves,
)
from dexgrip.training.demonstrations import seed_from_demonstrations
from dexgrip.training.loop import train
from dexgrip.training.skill_trainer import DEMO_SEED_OFFSET
from dexgrip.training.skill_training_env import make_skill_env

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_EPISODES",
    "DEMO_EPISODES",
    "FIG5_AGENTS",
    "QUICK_AGENTS",
    "Fig5Agent",
    "run_fig5",
]

SKILL = "rotate_right"
#: Online episodes per agent, seed and variant at the default budget.
DEFAULT_EPISODES = 500
#: Hand-coded rollouts that seed a warm-started table (the grasp start varies little).
DEMO_EPISODES = 20
CSV_COLUMNS = ("label", "algorithm", "alpha", "gamma", "epsilon", "lam", *CURVE_COLUMNS)


@dataclass(frozen=True)
class Fig5Agent:
    """One curve of Fig. 5: an algorithm and its parameters (constant alpha and epsilon)."""

    algorithm: str
    alpha: float
    epsilon: float = 0.1
    gamma: float = 0.9
    lam: float = 0.0

    @property
    def label(self) -> str:
        lam = f", lam={self.lam:g}" if self.algorithm.endswith("Lambda") else ""
        return f"{self.algorithm} (alpha={self.alpha:g}, eps={self.epsilon:g}{lam})"

    def columns(self) -> dict[str, Any]:
        """The agent's CSV columns."""
        return {
            "label": self.label,
            "algorithm": self.algorithm,
            "alpha": self.alpha,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "lam": self.lam,
        }


FIG5_AGENTS: tuple[Fig5Agent, ...] = (
    Fig5Agent("QLearning", 0.1),
    Fig5Agent("QLearning", 0.3),
    Fig5Agent("Sarsa", 0.1),
    Fig5Agent("Sarsa", 0.3),
    Fig5Agent("QLambda", 0.1, lam=0.5),
    Fig5Agent("QLambda", 0.1, lam=0.9),
    Fig5Agent("SarsaLambda", 0.1, lam=0.5),
    Fig5Agent("SarsaLambda", 0.1, lam=0.9),
)
QUICK_AGENTS: tuple[Fig5Agent, ...] = (
    Fig5Agent("QLearning", 0.3),
    Fig5Agent("SarsaLambda", 0.1, lam=0.9),
)


def make_tabular(env: Any, spec: Fig5Agent, seed: int) -> TabularAgent:
    """A fresh tabular agent of ``spec`` for ``env``'s spaces (replacing traces, q_init 0)."""
    kw: dict[str, Any] = {"alpha": spec.alpha, "gamma": spec.gamma, "epsilon": spec.epsilon}
    if spec.algorithm.endswith("Lambda"):
        kw.update(lam=spec.lam, trace="replacing")
    agent = AGENTS[spec.algorithm](env.observation_space, env.action_space, seed=seed, **kw)
    assert isinstance(agent, TabularAgent)
    return agent


def run_tabular(
    spec: Fig5Agent,
    variant: str,
    seed: int,
    episodes: int,
    max_steps: int,
    demo_episodes: int = DEMO_EPISODES,
) -> dict[str, Any]:
    """One job: train ``spec`` for ``episodes`` episodes; per-episode returns, lengths, wall s."""
    env = make_skill_env(SKILL, max_steps=max_steps)
    agent = make_tabular(env, spec, seed)
    t0 = time.perf_counter()
    try:
        if variant == "warm":
            seed_from_demonstrations(agent, env, SKILL, demo_episodes, seed=seed + DEMO_SEED_OFFSET)
        res = train(env, agent, episodes, seed=seed)
    finally:
        env.close()
    return {
        "returns": res.returns,
        "lengths": res.lengths,
        "wall_seconds": time.perf_counter() - t0,
    }


def check_budget(episodes: int, block: int, seeds: Sequence[int], variants: Sequence[str]) -> None:
    """Reject budgets no figure can be made from (one-line ``ValueError``)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if block > episodes:
        raise ValueError(f"block={block} is longer than episodes={episodes}")
    if not seeds:
        raise ValueError("give at least one seed, e.g. --seeds 0-4")
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants:
        raise ValueError(f"variants must be some of {VARIANTS}, got {tuple(variants)}")


def run_fig5(
    out_dir: str | os.PathLike[str],
    *,
    episodes: int = DEFAULT_EPISODES,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    variants: Sequence[str] = VARIANTS,
    quick: bool = False,
    agents: tuple[Fig5Agent, ...] | None = None,
    block: int = 25,
    max_steps: int = 50,
    demo_episodes: int = DEMO_EPISODES,
    workers: int = 2,
    progress: bool = False,
) -> dict[str, Path]:
    """Train every agent of Fig. 5 per seed and variant; write ``fig5.csv``, ``.png``, ``.md``.

    ``quick`` (for tests and a first look): :data:`QUICK_AGENTS`, the first two seeds,
    10-action episodes, 3 demonstrations and blocks of ``min(block, episodes)``.
    Returns ``{"csv": path, "png": path, "md": path}``.
    """
    specs = agents if agents is not None else (QUICK_AGENTS if quick else FIG5_AGENTS)
    if quick:
        seeds, max_steps = tuple(seeds)[:2], min(max_steps, 10)
        block, demo_episodes = min(block, max(episodes, 1)), min(demo_episodes, 3)
    check_budget(episodes, block, seeds, variants)
    rows = seeded_curve_rows(
        run_tabular,
        specs,
        variants,
        seeds,
        (episodes, max_steps, demo_episodes),
        block,
        workers=workers,
        label="fig5",
        progress=progress,
        cost=_cost,
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_curves(out / "fig5.csv", CSV_COLUMNS, rows)
    return write_report(csv_path, out, "fig5", FIG5_TITLE)


def _cost(job: tuple[Any, ...]) -> float:
    """Relative run time of a job: warm-started agents keep the ball longer."""
    return 2.0 if job[1] == "warm" else 1.0


FIG5_TITLE = "Fig. 5: learning rotate_right (z axis), tabular agents, 5^12 x 49"
