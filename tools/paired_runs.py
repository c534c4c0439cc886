"""Two runs' evaluations compared task by task (issue 20's headline comparison).

    python tools/paired_runs.py RUN HAND_CODED_RUN

Both runs must have the same seed and start: their evaluations then start task ``k`` from
the same orientation and, randomised, on the same drawn gripper (its sensors' noise follows
the options' actions). For
the nominal evaluation (``curves/orient_eval.csv``) and the randomised one
(``curves/orient_eval_randomized.csv``) it prints per run: true success, drops per attempt,
median and mean low-level actions; then the paired median difference, the ratio of the
medians and one-sided sign-test p-values (fewer / more low-level actions, ties left out).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from dexgrip.training.pipeline import load_run_config
from dexgrip.training.qualify import p_greater

CURVES = {"nominal": "orient_eval.csv", "randomised": "orient_eval_randomized.csv"}


def columns(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no episodes")
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def seed(run: Path) -> tuple[int, str]:
    """The run's seed and high-level start: evaluations with equal ones are paired."""
    cfg = load_run_config(run)
    return cfg.seed, cfg.orient.start


def describe(name: str, c: dict[str, np.ndarray]) -> str:
    low = c["low_level_actions"]
    return (
        f"  {name:<12} true success {c['true_success'].mean():6.1%}, drops "
        f"{c['drops'].sum() / low.size:.3f} per attempt, low-level median {np.median(low):g}"
        f" (mean {low.mean():.1f})"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("base", type=Path, help="the run to compare with (e.g. --skills hand-coded)")
    args = p.parse_args()
    if seed(args.run) != seed(args.base):
        raise SystemExit(f"seeds or starts differ ({seed(args.run)}, {seed(args.base)})")
    for world, name in CURVES.items():
        paths = (args.run / "curves" / name, args.base / "curves" / name)
        if not all(path.is_file() for path in paths):
            continue
        ours, base = (columns(path) for path in paths)
        n = min(ours["episode"].size, base["episode"].size)
        ours, base = ({k: v[:n] for k, v in c.items()} for c in (ours, base))
        diff = ours["low_level_actions"] - base["low_level_actions"]
        fewer, more = int((diff < 0).sum()), int((diff > 0).sum())
        ratio = np.median(ours["low_level_actions"]) / np.median(base["low_level_actions"])
        print(f"{world}, {n} tasks:")
        print(describe(args.run.name, ours))
        print(describe(args.base.name, base))
        print(
            f"  paired: median difference {np.median(diff):+g}, ratio of medians {ratio:.3f}, "
            f"{fewer} tasks fewer / {more} more (p fewer {p_greater(fewer, more):.3g}, "
            f"p more {p_greater(more, fewer):.3g})"
        )


if __name__ == "__main__":
    main()
