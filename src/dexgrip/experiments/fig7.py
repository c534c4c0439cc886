"""Fig. 7 of the paper: high-level actions per learning episode of the orientation task.

``dexgrip reproduce fig7 [--out OUT_DIR] [--episodes 50] [--seeds 0-4] [--options DIR]``.

Each seed is one high-level learning run (SMDP Q-learning over the frozen options, the
pipeline's defaults of :class:`~dexgrip.training.hierarchical.OrientTrainingConfig`) in its own
run folder ``OUT_DIR/seed-N``, run in parallel processes. Writes ``fig7.csv`` (long format:
seed, episode, high- and low-level actions, drops, success), ``fig7.png`` (each seed thin, the
mean over seeds thick) and ``fig7.json`` (per seed: episodes until the greedy policy was
robust and until it was stable, median actions of the last 10 episodes, greedy evaluation results).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip.training.config import resolve
from dexgrip.training.pipeline import run_pipeline
from dexgrip.training.run_folder import (
    RunFolder,
    atomic_write_csv,
    atomic_write_json,
    pyplot,
    read_csv,
    save_figure,
)

__all__ = ["CSV_COLUMNS", "plot_fig7", "run_fig7"]

CSV_COLUMNS = ("seed", "episode", "high_level_actions", "low_level_actions", "drops", "success")


def _one(folder: str, layer: dict[str, Any]) -> dict[str, Any]:
    cfg = resolve(layer, source="fig7")
    return run_pipeline(folder, cfg, force=True, quiet=True, command="fig7", plots=False)


def run_fig7(
    out_dir: str | os.PathLike[str],
    *,
    episodes: int = 50,
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    options: str | os.PathLike[str] | None = None,
    eval_episodes: int = 20,
    quick: bool = False,
    workers: int = 2,
    force: bool = False,
) -> dict[str, Path]:
    """Run the high level for every seed; write ``fig7.csv``, ``fig7.png``, ``fig7.json``.

    ``options``: an options folder (e.g. ``RUN/options`` of a ``dexgrip run``); ``None`` = the
    hand-coded gaits. ``quick``: 8 episodes, 2 seeds, 3 evaluation episodes.
    """
    if quick:
        episodes, seeds, eval_episodes = min(episodes, 8), tuple(seeds)[:2], min(eval_episodes, 3)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not seeds:
        raise ValueError("give at least one seed")
    out = Path(out_dir)
    RunFolder(out).prepare(force=force)
    skills = "hand-coded" if options is None else str(options)
    layers = {
        s: {
            "run": {"seed": int(s), "skills": skills},
            "orient": {"episodes": episodes, "eval_episodes": eval_episodes},
        }
        for s in seeds
    }
    folders = {s: str(out / f"seed-{s}") for s in seeds}
    if workers > 1 and len(seeds) > 1:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(seeds)), mp_context=ctx) as pool:
            futs = {s: pool.submit(_one, folders[s], layers[s]) for s in seeds}
            summaries = {s: f.result() for s, f in futs.items()}
    else:
        summaries = {s: _one(folders[s], layers[s]) for s in seeds}
    rows, curves, per_seed = [], {}, {}
    for s in seeds:
        c = read_csv(Path(folders[s]) / "curves" / "orient_train.csv")
        curves[s] = c
        for k in range(c["episode"].size):
            rows.append(
                [
                    s,
                    int(c["episode"][k]) + 1,
                    int(c["high_level_actions"][k]),
                    int(c["low_level_actions"][k]),
                    int(c["drops"][k]),
                    int(c["success"][k]),
                ]
            )
        sm = summaries[s]
        per_seed[str(s)] = {
            "robust_after": sm["robust_after"],
            "stable_after": sm["stable_after"],
            "last_policy_change": sm["last_policy_change"],
            "median_high_level_actions_last10": float(np.median(c["high_level_actions"][-10:])),
            "median_low_level_actions_last10": float(np.median(c["low_level_actions"][-10:])),
            "eval": {
                k: sm[k]
                for k in (
                    "success_rate",
                    "median_high_level_actions",
                    "median_low_level_actions",
                    "drop_rate",
                )
            },
            "wall_seconds": sm["wall_seconds"],
        }
    csv_path = atomic_write_csv(out / "fig7.csv", CSV_COLUMNS, rows)
    json_path = atomic_write_json(
        out / "fig7.json",
        {"episodes": episodes, "seeds": list(seeds), "options": skills, "per_seed": per_seed},
    )
    png_path = plot_fig7(csv_path, out / "fig7.png")
    return {"csv": csv_path, "png": png_path, "json": json_path}


def plot_fig7(csv_path: str | os.PathLike[str], png_path: str | os.PathLike[str]) -> Path:
    """High-level actions per learning episode: every seed thin, their mean thick."""
    plt = pyplot()
    data = read_csv(csv_path)
    seeds = np.unique(data["seed"])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    n = int(data["episode"].max())
    mean = np.full(n, np.nan)
    stack = []
    for s in seeds:
        m = data["seed"] == s
        ep, hl = data["episode"][m], data["high_level_actions"][m]
        ax.plot(ep, hl, lw=0.8, alpha=0.5, label=f"seed {int(s)}")
        row = np.full(n, np.nan)
        row[ep.astype(int) - 1] = hl
        stack.append(row)
    if stack:
        mean = np.nanmean(np.vstack(stack), axis=0)
        ax.plot(np.arange(1, n + 1), mean, lw=2.2, color="k", label="mean")
    ax.set_xlabel("learning episode")
    ax.set_ylabel("high-level actions")
    ax.set_title("Fig. 7: high-level actions per learning episode")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, plt, png_path)
