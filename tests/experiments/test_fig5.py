"""Fig. 5 reproduction: a tiny budget writes every seed's curve, the banded PNG and the table,
the same whatever the number of workers; the table's numbers are the bands of the CSV."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from dexgrip.experiments.band_report import FINAL_EPISODES
from dexgrip.experiments.bands import band, final_values
from dexgrip.experiments.fig5 import CSV_COLUMNS, QUICK_AGENTS, run_fig5
from dexgrip.experiments.seeded import read_curves


def _rows(path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        return list(reader)


def test_quick_fig5_writes_every_seed_and_the_bands(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    paths = run_fig5(tmp_path / "w2", episodes=4, seeds=(3, 5), quick=True, block=2, workers=2)
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = _rows(paths["csv"])
    # 2 agents x 2 variants x 2 seeds x 2 blocks
    assert len(rows) == 2 * 2 * 2 * 2
    assert {r["label"] for r in rows} == {a.label for a in QUICK_AGENTS}
    assert {(r["variant"], r["seed"]) for r in rows} == {
        (v, s) for v in ("scratch", "warm") for s in ("3", "5")
    }
    for r in rows:
        assert abs(float(r["reward_per_step"])) < 50.0  # degrees per action, or -1 below gamma
        assert 1.0 <= float(r["steps_per_episode"]) <= 10.0  # quick: 10-action episodes
    # one worker gives the same curves
    one = run_fig5(tmp_path / "w1", episodes=4, seeds=(3, 5), quick=True, block=2, workers=1)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa: E731
    assert strip(_rows(one["csv"])) == strip(rows)
    # the table holds each agent's final mean and t interval over the seeds, from the CSV
    table = paths["md"].read_text(encoding="utf-8")
    assert "from scratch" in table and "warm-started" in table
    for curves in read_curves(paths["csv"]):
        assert curves.reward_per_step.shape == (2, 2)
        blocks = min(FINAL_EPISODES // 2, 2)
        b = band(final_values(curves.reward_per_step, blocks))
        cell = f"{float(b.mean):.2f} [{float(b.low):.2f}, {float(b.high):.2f}]"
        assert f"| {curves.label} | {cell} |" in table
        assert np.all(b.low <= b.mean) and np.all(b.mean <= b.high)
    assert re.search(r"Best final: .+; worst: .+", table)


def test_warm_start_begins_near_the_gait(tmp_path) -> None:
    """A table seeded from the gait starts far above an empty one on the same starts: over the
    first two episodes of the paper's 50-action episodes, every seed."""
    pytest.importorskip("matplotlib")
    agent = QUICK_AGENTS[1:]
    paths = run_fig5(
        tmp_path, episodes=2, seeds=(0, 1), agents=agent, block=2, max_steps=50, workers=1,
        demo_episodes=2,
    )  # fmt: skip
    by = {(r["variant"], r["seed"]): float(r["reward_per_step"]) for r in _rows(paths["csv"])}
    for seed in ("0", "1"):
        assert by["warm", seed] > by["scratch", seed] + 2.0


def test_fig5_rejects_bad_budgets(tmp_path) -> None:
    with pytest.raises(ValueError, match="episodes"):
        run_fig5(tmp_path, episodes=0)
    with pytest.raises(ValueError, match="block"):
        run_fig5(tmp_path, episodes=10, block=25)
    with pytest.raises(ValueError, match="seed"):
        run_fig5(tmp_path, episodes=10, block=5, seeds=())
    with pytest.raises(ValueError, match="variants"):
        run_fig5(tmp_path, episodes=10, block=5, variants=("cold",))
