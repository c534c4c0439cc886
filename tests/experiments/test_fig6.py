"""Fig. 6 reproduction: a quick run writes the CSV and PNG; curves are finite; tiles beat random."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from dexgrip.experiments.fig6 import CSV_COLUMNS, QUICK_AGENTS, Fig6Agent, make_features, run_fig6


def test_quick_fig6_writes_csv_and_png(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    paths = run_fig6(tmp_path / "fig6", episodes=12, seed=0, quick=True, block=6, workers=1)
    assert paths["csv"].exists() and paths["png"].exists()
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with paths["csv"].open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        rows = list(reader)
    assert len(rows) == 2 * len(QUICK_AGENTS)  # 12 episodes in blocks of 6
    labels = {r["label"] for r in rows}
    assert len(labels) == len(QUICK_AGENTS)
    assert {r["features"] for r in rows} >= {"table", "tiles_all", "tiles_fingers", "rbf"}
    assert {r["algorithm"] for r in rows} >= {"SarsaLambda", "LinearSarsaLambda", "LSPI"}
    assert [int(r["episode"]) for r in rows[:2]] == [6, 12]
    for r in rows:
        value = float(r["reward_per_step"])
        assert math.isfinite(value) and -1.0 - 1e-9 <= value < 50.0
        assert 1.0 <= float(r["steps_per_episode"]) <= 10.0  # quick: 10-action episodes
    curves: dict[str, list[float]] = {}
    for r in rows:
        curves.setdefault(r["features"] + ":" + r["algorithm"], []).append(
            float(r["reward_per_step"])
        )
    assert len(curves["tiles_all:LinearSarsaLambda"]) == 2


def test_quick_fig6_tile_coding_beats_random_over_seeds(tmp_path) -> None:
    """A real but cheap threshold: over the first three seeds, the paper's tile coder's last
    block beats the random policy's mean over the same 12 episodes. One seed's 12 episodes
    are too few to tell them apart (the seeds' own results scatter by several reward per
    step), so the test averages the first three seeds, not a chosen one."""
    pytest.importorskip("matplotlib")
    learned, random = [], []
    for seed in range(3):
        paths = run_fig6(
            tmp_path / f"s{seed}", episodes=12, seed=seed, quick=True, block=6, workers=1
        )
        with paths["csv"].open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        tiles = [float(r["reward_per_step"]) for r in rows if r["features"] == "tiles_all"]
        none = [float(r["reward_per_step"]) for r in rows if r["algorithm"] == "Random"]
        learned.append(tiles[-1])
        random.append(float(np.mean(none)))
    assert np.mean(learned) > np.mean(random)


def test_fig6_rejects_bad_input(tmp_path) -> None:
    with pytest.raises(ValueError, match="episodes"):
        run_fig6(tmp_path, episodes=0, seed=0)
    with pytest.raises(ValueError, match="block"):
        run_fig6(tmp_path, episodes=10, seed=0, block=25)
    with pytest.raises(ValueError, match="features"):
        Fig6Agent("LinearSarsaLambda", "bogus")
    with pytest.raises(ValueError, match="feature map"):
        make_features("table", np.full(12, -1.0), np.ones(12))
