"""Fig. 6 reproduction: a tiny budget writes every seed's curve of every agent in both variants;
tile coding beats the random policy; the linear warm start makes the gait greedy."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from dexgrip.agents.linear import LinearSarsaLambda
from dexgrip.envs.actions import N_ACTIONS
from dexgrip.experiments.fig6 import (
    CSV_COLUMNS,
    QUICK_AGENTS,
    SKILL,
    Fig6Agent,
    make_features,
    run_fig6,
)
from dexgrip.experiments.warm_start import (
    concatenate,
    gait_rollouts,
    seed_linear_from_demonstrations,
)
from dexgrip.training.skill_training_env import make_skill_env


def _rows(path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        return list(reader)


def test_quick_fig6_writes_csv_png_and_table(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    paths = run_fig6(tmp_path / "fig6", episodes=6, quick=True, block=3, workers=2)
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = _rows(paths["csv"])
    assert len(rows) == len(QUICK_AGENTS) * 2 * 2 * 2  # variants x seeds x blocks
    assert {r["features"] for r in rows} >= {"table", "tiles_all", "tiles_fingers", "rbf"}
    assert {r["algorithm"] for r in rows} >= {"SarsaLambda", "LinearSarsaLambda", "LSPI"}
    assert {(r["variant"], r["seed"]) for r in rows} == {
        (v, s) for v in ("scratch", "warm") for s in ("0", "1")
    }
    for r in rows:
        assert math.isfinite(float(r["reward_per_step"]))
        assert 1.0 <= float(r["steps_per_episode"]) <= 10.0  # quick: 10-action episodes
    table = paths["md"].read_text(encoding="utf-8")
    labels = {r["label"] for r in rows}
    assert len(labels) == len(QUICK_AGENTS)
    for label in labels:
        assert table.count(f"| {label} |") == 2  # one row per variant
    random = [r for r in rows if r["algorithm"] == "Random"]  # no warm start for it
    scratch = [r["reward_per_step"] for r in random if r["variant"] == "scratch"]
    assert scratch == [r["reward_per_step"] for r in random if r["variant"] == "warm"]


def test_quick_fig6_tile_coding_beats_random_over_seeds(tmp_path) -> None:
    """A real but cheap threshold: over three seeds, the paper's tile coder's last block beats
    the random policy's mean over the same 12 episodes (one seed's 12 episodes are too few)."""
    pytest.importorskip("matplotlib")
    agents = (Fig6Agent("LinearSarsaLambda", "tiles_all", alpha=0.1 / 16), QUICK_AGENTS[-1])
    paths = run_fig6(
        tmp_path, episodes=12, seeds=(0, 1, 2), variants=("scratch",), agents=agents,
        block=6, max_steps=10, workers=1,
    )  # fmt: skip
    rows = _rows(paths["csv"])
    learned = [float(r["reward_per_step"]) for r in rows if r["block"] == "1" and r["lam"] != "0.0"]
    random = [float(r["reward_per_step"]) for r in rows if r["algorithm"] == "Random"]
    assert len(learned) == 3 and len(random) == 6
    assert np.mean(learned) > np.mean(random)


def test_linear_warm_start_makes_the_gait_greedy() -> None:
    """After the replay every demonstrated state prefers the gait's action (its rewards are
    positive and the other actions keep Q = 0), on the paper's tiles."""
    env = make_skill_env(SKILL, max_steps=12, env_kwargs={"obs_mode": "continuous"})
    try:
        space = env.observation_space
        feats = make_features("tiles_all", space.low, space.high)
        agent = LinearSarsaLambda(
            space, env.action_space, features=feats, alpha=0.01, gamma=0.9, epsilon=0.1, seed=0
        )
        rollouts = gait_rollouts(env, SKILL, 2, seed=4)
    finally:
        env.close()
    demo = concatenate(rollouts)
    assert len(demo) == sum(len(r) for r in rollouts) == 24
    assert demo.rewards.sum() > 0  # the gait turns the ball the right way from the grasp
    assert seed_linear_from_demonstrations(agent, rollouts, sweeps=2) == 48
    greedy = [agent.greedy_action(x) for x in demo.obs]
    assert np.mean(np.array(greedy) == demo.actions) >= 0.9
    assert agent.weights.shape == (N_ACTIONS, feats.n_features)
    with pytest.raises(ValueError, match="alpha"):
        seed_linear_from_demonstrations(agent, rollouts, alpha=0.0)


def test_fig6_rejects_bad_input(tmp_path) -> None:
    with pytest.raises(ValueError, match="episodes"):
        run_fig6(tmp_path, episodes=0)
    with pytest.raises(ValueError, match="block"):
        run_fig6(tmp_path, episodes=10, block=25)
    with pytest.raises(ValueError, match="features"):
        Fig6Agent("LinearSarsaLambda", "bogus")
    with pytest.raises(ValueError, match="feature map"):
        make_features("table", np.full(12, -1.0), np.ones(12))
