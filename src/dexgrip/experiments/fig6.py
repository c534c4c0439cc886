"""Fig. 6 of the paper: continuous-state agents against the tabular agent on the z-rotation skill.

``dexgrip reproduce fig6 [--out OUT_DIR] [--episodes 400] [--seeds 0-4] [--quick]``.

As Fig. 5 (:mod:`dexgrip.experiments.fig5`): every agent learns ``rotate_right`` with the
paper's reward (1) from the ``grasp`` start, no shaping, once per seed and per variant
(``scratch``; ``warm``: seeded from :data:`~dexgrip.experiments.fig5.DEMO_EPISODES` rollouts
of the hand-coded gait first, :mod:`dexgrip.experiments.warm_start`), reward per step averaged
over blocks of 25 episodes. The continuous agents see the 12 measured actor positions scaled
to [-1, 1] (``obs_mode="continuous"``); the feature bounds are that Box (random episodes reach
both ends of every actor's range). Curves:

- the tabular baseline of Fig. 5 (discrete observations, 5^12 x 49 table);
- true online SARSA(lambda) with hashed tile coding, the paper's 16 tilings x 8 partitions over
  all 12 dimensions, and the same over the 4 finger groups of 3 actors;
- true online SARSA(lambda) with Gaussian RBFs, 4 centres per dimension (4^12, only the 16
  nearest evaluated, normalised);
- LSPI on the paper's tiles, epsilon-greedy samples, refit every 25 episodes;
- a uniformly random policy (reference; the same in both variants).

Writes ``fig6.csv`` (every seed's curve: the columns of ``fig5.csv`` plus ``features``),
``fig6.png`` (mean and 95% band per agent, one panel per variant) and ``fig6.md`` (the
summary table).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip.agents.features import RBFFeatures, SparseFeatures, TileCoder
from dexgrip.agents.linear import LinearSarsaLambda
from dexgrip.agents.lspi import LSPI
from dexgrip.experiments.band_report import write_report
from dexgrip.experiments.fig5 import (
    DEMO_EPISODES,
    DEMO_SEED_OFFSET,
    SKILL,
    Fig5Agent,
    check_budget,
    run_tabular,
)
from dexgrip.experiments.seeded import (
    CURVE_COLUMNS,
    VARIANTS,
    seeded_curve_rows,
    write_curves,
)
from dexgrip.experiments.warm_start import (
    concatenate,
    gait_rollouts,
    seed_linear_from_demonstrations,
)
from dexgrip.training.loop import evaluate, train
from dexgrip.training.skill_eval import RandomPolicy
from dexgrip.training.skill_training_env import make_skill_env

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_EPISODES",
    "FIG6_AGENTS",
    "QUICK_AGENTS",
    "Fig6Agent",
    "make_features",
    "run_fig6",
]

#: Online episodes per agent, seed and variant at the default budget.
DEFAULT_EPISODES = 400
CSV_COLUMNS = (
    "label",
    "algorithm",
    "features",
    "alpha",
    "gamma",
    "epsilon",
    "lam",
    *CURVE_COLUMNS,
)
FEATURES = ("table", "tiles_all", "tiles_fingers", "rbf", "none")
_FEATURE_NAMES = {
    "table": "5^12 table",
    "tiles_all": "tiles 16x8, 12-D",
    "tiles_fingers": "tiles 16x8, 4 finger groups",
    "rbf": "RBF 4^12, 16 nearest",
    "none": "",
}


@dataclass(frozen=True)
class Fig6Agent:
    """One curve of Fig. 6: an algorithm, its features and parameters.

    ``algorithm`` is ``"SarsaLambda"`` (tabular, discrete obs), ``"LinearSarsaLambda"``,
    ``"LSPI"`` or ``"Random"``. ``alpha`` is the step size per update (for tiles already
    divided by the active tiles). ``refit_every``/``max_samples``/``max_iterations``: LSPI only.
    """

    algorithm: str
    features: str
    alpha: float = 0.0
    epsilon: float = 0.1
    gamma: float = 0.9
    lam: float = 0.9
    refit_every: int = 25
    max_samples: int = 2_000
    max_iterations: int = 5

    def __post_init__(self) -> None:
        if self.features not in FEATURES:
            raise ValueError(f"features must be one of {FEATURES}, got {self.features!r}")

    @property
    def label(self) -> str:
        if self.algorithm == "Random":
            return "random policy"
        feats = _FEATURE_NAMES[self.features]
        if self.algorithm == "LSPI":
            return f"LSPI ({feats}, eps={self.epsilon:g}, refit/{self.refit_every} ep)"
        return f"{self.algorithm} ({feats}, alpha={self.alpha:g}, lam={self.lam:g})"

    def columns(self) -> dict[str, Any]:
        """The agent's CSV columns."""
        return {
            "label": self.label,
            "algorithm": self.algorithm,
            "features": self.features,
            "alpha": self.alpha,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "lam": self.lam,
        }


FIG6_AGENTS: tuple[Fig6Agent, ...] = (
    Fig6Agent("SarsaLambda", "table", alpha=0.1),
    Fig6Agent("LinearSarsaLambda", "tiles_all", alpha=0.1 / 16),
    Fig6Agent("LinearSarsaLambda", "tiles_fingers", alpha=0.1 / 64),
    Fig6Agent("LinearSarsaLambda", "rbf", alpha=0.1),
    Fig6Agent("LSPI", "tiles_all", lam=0.0),
    Fig6Agent("Random", "none", epsilon=1.0, lam=0.0),
)
QUICK_AGENTS: tuple[Fig6Agent, ...] = FIG6_AGENTS


def make_features(kind: str, low: np.ndarray, high: np.ndarray) -> SparseFeatures:
    """The feature map named ``kind`` (``tiles_all``, ``tiles_fingers``, ``rbf``) over bounds."""
    if kind == "tiles_all":
        return TileCoder(low, high, n_tilings=16, partitions=8, subsets="all")
    if kind == "tiles_fingers":
        return TileCoder(low, high, n_tilings=16, partitions=8, subsets=3)
    if kind == "rbf":
        return RBFFeatures(low, high, centres=4, width=0.5, max_active=16, normalize=True)
    raise ValueError(f"no feature map for {kind!r}")


def _make_agent(spec: Fig6Agent, env: Any, seed: int) -> LinearSarsaLambda | LSPI:
    space = env.observation_space
    low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    feats = make_features(spec.features, low, high)
    if spec.algorithm == "LinearSarsaLambda":
        return LinearSarsaLambda(
            space, env.action_space, features=feats, alpha=spec.alpha,
            gamma=spec.gamma, epsilon=spec.epsilon, lam=spec.lam, seed=seed,
        )  # fmt: skip
    if spec.algorithm == "LSPI":
        return LSPI(
            space, env.action_space, features=feats, gamma=spec.gamma,
            epsilon=spec.epsilon, refit_every=spec.refit_every,
            max_samples=spec.max_samples, max_iterations=spec.max_iterations, seed=seed,
        )  # fmt: skip
    raise ValueError(f"unknown algorithm {spec.algorithm!r}")


def _warm_start(agent: LinearSarsaLambda | LSPI, env: Any, seed: int, demos: int) -> None:
    rollouts = gait_rollouts(env, SKILL, demos, seed=seed + DEMO_SEED_OFFSET)
    if isinstance(agent, LSPI):
        agent.fit(concatenate(rollouts))
    else:
        seed_linear_from_demonstrations(agent, rollouts)


def run_agent(
    spec: Fig6Agent,
    variant: str,
    seed: int,
    episodes: int,
    max_steps: int,
    demo_episodes: int = DEMO_EPISODES,
) -> dict[str, Any]:
    """One job: train (``Random``: run) ``spec``; per-episode returns, lengths and wall s."""
    if spec.algorithm == "SarsaLambda" and spec.features == "table":
        tab = Fig5Agent("SarsaLambda", spec.alpha, spec.epsilon, spec.gamma, spec.lam)
        return run_tabular(tab, variant, seed, episodes, max_steps, demo_episodes)
    env = make_skill_env(SKILL, max_steps=max_steps, env_kwargs={"obs_mode": "continuous"})
    t0 = time.perf_counter()
    try:
        if spec.algorithm == "Random":
            res = evaluate(env, RandomPolicy(seed), episodes, seed=seed)
        else:
            agent = _make_agent(spec, env, seed)
            if variant == "warm":
                _warm_start(agent, env, seed, demo_episodes)
            res = train(env, agent, episodes, seed=seed)
    finally:
        env.close()
    return {
        "returns": res.returns,
        "lengths": res.lengths,
        "wall_seconds": time.perf_counter() - t0,
    }


def run_fig6(
    out_dir: str | os.PathLike[str],
    *,
    episodes: int = DEFAULT_EPISODES,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    variants: Sequence[str] = VARIANTS,
    quick: bool = False,
    agents: tuple[Fig6Agent, ...] | None = None,
    block: int = 25,
    max_steps: int = 40,
    demo_episodes: int = DEMO_EPISODES,
    workers: int = 2,
    progress: bool = False,
) -> dict[str, Path]:
    """Train every agent of Fig. 6 per seed and variant; write ``fig6.csv``, ``.png``, ``.md``.

    ``quick``: at most 12 episodes of 10 actions, the first two seeds, 3 demonstrations,
    blocks of ``min(block, episodes)`` and LSPI refits every ``max(1, episodes // 3)``
    episodes (for tests). Returns ``{"csv": path, "png": path, "md": path}``.
    """
    specs = agents if agents is not None else (QUICK_AGENTS if quick else FIG6_AGENTS)
    if quick:
        episodes, seeds, max_steps = min(episodes, 12), tuple(seeds)[:2], min(max_steps, 10)
        block, demo_episodes = min(block, max(episodes, 1)), min(demo_episodes, 3)
        refit = max(1, episodes // 3)
        specs = tuple(replace(s, refit_every=refit) if s.algorithm == "LSPI" else s for s in specs)
    check_budget(episodes, block, seeds, variants)
    rows = seeded_curve_rows(
        run_agent,
        specs,
        variants,
        seeds,
        (episodes, max_steps, demo_episodes),
        block,
        workers=workers,
        label="fig6",
        progress=progress,
        cost=_cost,
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = write_curves(out / "fig6.csv", CSV_COLUMNS, rows)
    return write_report(csv_path, out, "fig6", FIG6_TITLE)


def _cost(job: tuple[Any, ...]) -> float:
    """Relative run time of a job (LSPI's refits cost most, warm starts add rollouts)."""
    spec, variant = job[0], job[1]
    base = {"LSPI": 4.0, "LinearSarsaLambda": 2.0}.get(spec.algorithm, 1.0)
    return base * (1.5 if variant == "warm" else 1.0)


FIG6_TITLE = "Fig. 6: learning rotate_right (z axis), continuous agents vs. tabular"
