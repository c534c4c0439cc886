"""Seed lists, variants, the job pool and the curve CSV shared by Figs. 5 and 6."""

from __future__ import annotations

import numpy as np
import pytest

from dexgrip.experiments.seeded import (
    CURVE_COLUMNS,
    curve_rows,
    parse_seeds,
    parse_variants,
    read_curves,
    run_jobs,
    write_curves,
)


def test_parse_seeds_ranges_and_lists() -> None:
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("0,1,2") == (0, 1, 2)
    assert parse_seeds("7") == (7,)
    assert parse_seeds("0-2, 9") == (0, 1, 2, 9)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("4-0", "'4-0': a range runs upwards, e.g. 0-4"),
        ("x", "'x' is not a seed"),
        ("-1", "'-1' is not a seed"),
        ("0,,1", "'' is not a seed"),
        ("0-2,1", "names a seed twice"),
    ],
)
def test_parse_seeds_refuses_bad_input(text: str, message: str) -> None:
    with pytest.raises(ValueError, match="--seeds") as err:
        parse_seeds(text)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_parse_variants() -> None:
    assert parse_variants("both") == ("scratch", "warm")
    assert parse_variants("warm") == ("warm",)
    with pytest.raises(ValueError, match="--variant 'cold': choose scratch, warm or both"):
        parse_variants("cold")


def test_run_jobs_keeps_the_order_of_the_jobs() -> None:
    jobs = [([("k", k)],) for k in range(5)]
    cost = lambda job: float(job[0][0][1])  # noqa: E731 - the last job starts first
    for workers in (1, 2):
        out = run_jobs(dict, jobs, workers=workers, cost=cost if workers == 1 else None)
        assert out == [{"k": k} for k in range(5)]
    with pytest.raises(ValueError, match="workers"):
        run_jobs(dict, jobs, workers=0)


def test_curve_rows_round_trip(tmp_path) -> None:
    """Blocks of 2 episodes: reward per step = return / length, averaged per block; the CSV
    reads back as seeds x blocks per (variant, agent)."""
    cols = ("label", "algorithm", *CURVE_COLUMNS)
    rows = []
    for seed in (0, 1):
        result = {
            "returns": np.array([2.0, 4.0, 6.0, 8.0, 1.0]) * (seed + 1),
            "lengths": np.array([1, 2, 3, 4, 5]),
            "wall_seconds": 1.5,
        }
        rows += curve_rows({"label": "a", "algorithm": "Q"}, "scratch", seed, result, 2)
    assert [r["episode"] for r in rows[:2]] == [2, 4]
    assert [r["steps_per_episode"] for r in rows[:2]] == [1.5, 3.5]
    (curves,) = read_curves(write_curves(tmp_path / "c.csv", cols, rows))
    assert curves.seeds == (0, 1) and curves.variant == "scratch"
    np.testing.assert_array_equal(curves.episodes, [2, 4])
    np.testing.assert_allclose(curves.reward_per_step, [[2.0, 2.0], [4.0, 4.0]])
