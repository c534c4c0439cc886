"""The figure and the table of a Fig. 5/6 curve CSV: mean and 95% band per agent and variant.

:func:`plot_bands` draws one panel per variant (from scratch, warm-started) on the paper's
axes: reward per step, one point per block of episodes, the mean over seeds as a line and
its t interval (:mod:`dexgrip.experiments.bands`) as a shaded band. :func:`summary_table`
gives, per variant and agent, the final reward per step (the mean over the last
:data:`FINAL_EPISODES` episodes of each seed; mean and 95% interval over seeds), the
episodes until the mean curve first reaches 90% of that final value, and whether the bands
of the best and the worst agent overlap at the end.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dexgrip._atomic import atomic_write_bytes, atomic_write_text
from dexgrip.experiments.bands import band, episodes_to_reach, final_values
from dexgrip.experiments.seeded import VARIANT_TITLES, Curves, read_curves

__all__ = [
    "CONFIDENCE",
    "FINAL_EPISODES",
    "REACH_FRACTION",
    "plot_bands",
    "summary_table",
    "write_report",
]

CONFIDENCE = 0.95
#: The final value of a run is its mean reward per step over this many last episodes.
FINAL_EPISODES = 100
#: Episodes to reach this fraction of the final value are reported.
REACH_FRACTION = 0.9


def final_blocks(curves: Curves) -> int:
    """Blocks that make up the last :data:`FINAL_EPISODES` episodes (at least 1, at most all)."""
    episodes = curves.episodes
    block = int(episodes[0]) if episodes.size else 1
    return int(min(max(FINAL_EPISODES // block, 1), episodes.size))


def plot_bands(curves: Sequence[Curves], png_path: str | os.PathLike[str], *, title: str) -> Path:
    """One panel per variant: per agent the mean over seeds and its 95% band (PNG, atomic)."""
    import matplotlib  # optional (the plot extra): imported only to draw

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = [v for v in VARIANT_TITLES if any(c.variant == v for c in curves)]
    algorithms = {c.label: c.algorithm for c in curves}
    labels = list(algorithms)
    colours = {lab: plt.get_cmap("tab10")(k % 10) for k, lab in enumerate(labels)}
    fig, axes = plt.subplots(
        1, len(variants), figsize=(6.2 * len(variants), 5.2), dpi=120, sharey=True, squeeze=False
    )
    block = 25
    for ax, variant in zip(axes[0], variants, strict=True):
        for c in (c for c in curves if c.variant == variant):
            b = band(c.reward_per_step, CONFIDENCE)
            random = c.algorithm == "Random"
            colour = "0.45" if random else colours[c.label]
            ax.plot(c.episodes, b.mean, color=colour, lw=1.4, ls=":" if random else "-")
            if b.n > 1:
                ax.fill_between(c.episodes, b.low, b.high, color=colour, alpha=0.18, lw=0)
            block = int(c.episodes[0])
        ax.set_title(VARIANT_TITLES[variant], fontsize=10)
        ax.set_xlabel("episode")
        ax.grid(True, alpha=0.3)
    n = max(c.reward_per_step.shape[0] for c in curves)
    axes[0][0].set_ylabel(f"reward per step (mean of {block} episodes)")
    grey = {lab: "0.45" for lab, alg in algorithms.items() if alg == "Random"}
    handles = [
        plt.Line2D([], [], color=grey.get(lab, colours[lab]), lw=1.6, label=lab) for lab in labels
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=7.5, frameon=False)
    fig.suptitle(f"{title}\nmean over {n} seeds, shaded: {CONFIDENCE:.0%} confidence band")
    fig.tight_layout(rect=(0, 0.06 + 0.028 * ((len(labels) + 1) // 2), 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(png_path, buf.getvalue())


def _interval(x: np.ndarray) -> tuple[float, float, float]:
    b = band(x, CONFIDENCE)
    return float(b.mean), float(b.low), float(b.high)


def summary_table(curves: Sequence[Curves]) -> str:
    """Markdown: per variant, a table of the agents' final values and episodes to 90%."""
    parts = []
    for variant, title in VARIANT_TITLES.items():
        group = [c for c in curves if c.variant == variant]
        if not group:
            continue
        k = final_blocks(group[0])
        block = int(group[0].episodes[0])
        last = int(group[0].episodes[-1])
        n = group[0].reward_per_step.shape[0]
        lines = [
            f"**{title}** ({n} seeds, {last} episodes; final = mean of episodes "
            f"{last - k * block + 1}-{last}):",
            "",
            f"| agent | final reward per step, mean [{CONFIDENCE:.0%} interval] "
            f"| episodes to {REACH_FRACTION:.0%} of final | steps per episode, final "
            "| wall s per run |",
            "| --- | ---: | ---: | ---: | ---: |",
        ]
        finals = {}
        for c in group:
            m, lo, hi = _interval(final_values(c.reward_per_step, k))
            finals[c.label] = (m, lo, hi)
            reach = episodes_to_reach(band(c.reward_per_step).mean, m, block, REACH_FRACTION)
            steps = float(final_values(c.steps_per_episode, k).mean())
            wall = float(np.mean(c.wall_seconds))
            lines.append(
                f"| {c.label} | {m:.2f} [{lo:.2f}, {hi:.2f}] | "
                f"{'-' if reach is None else reach} | {steps:.1f} | {wall:.1f} |"
            )
        lines += ["", _best_worst(group, finals)]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


def _best_worst(group: Sequence[Curves], finals: dict[str, tuple[float, float, float]]) -> str:
    learners = [c for c in group if c.algorithm != "Random"]
    if len(learners) < 2:
        return ""
    best = max(learners, key=lambda c: finals[c.label][0])
    worst = min(learners, key=lambda c: finals[c.label][0])
    (_, blo, _), (_, _, whi) = finals[best.label], finals[worst.label]
    if np.isnan([blo, whi]).any():
        return f"Best final: {best.label}; worst: {worst.label} (one seed: no interval)."
    if blo > whi:
        verdict = "the intervals do not overlap"
    else:
        verdict = "the intervals overlap: these two cannot be told apart at this budget"
    lb, lw = band(best.reward_per_step), band(worst.reward_per_step)
    last = "overlap" if lb.low[-1] <= lw.high[-1] else "do not overlap"
    return (
        f"Best final: {best.label}; worst: {worst.label}; {verdict} "
        f"(their bands at the last block {last})."
    )


def write_report(
    csv_path: str | os.PathLike[str], out_dir: str | os.PathLike[str], name: str, title: str
) -> dict[str, Path]:
    """``NAME.png`` and ``NAME.md`` in ``out_dir`` from the curve CSV ``csv_path``."""
    curves = read_curves(csv_path)
    out = Path(out_dir)
    png = plot_bands(curves, out / f"{name}.png", title=title)
    md = atomic_write_text(out / f"{name}.md", summary_table(curves))
    return {"csv": Path(csv_path), "png": png, "md": md}
