"""Confidence bands over seeds: Student's t interval of a mean, per curve point.

For ``n`` seeds with values ``x_1..x_n`` at one point of a learning curve the band is the
two-sided interval of the mean ``m``::

    m +- t(1 - (1 - c) / 2, n - 1) * s / sqrt(n)

with ``s`` the sample standard deviation (``ddof=1``) and ``t`` the Student's t quantile of
``n - 1`` degrees of freedom (``c = 0.95``: 2.776 for 5 seeds). The quantile comes from the
exact two-sided t probability for integer degrees of freedom (Abramowitz & Stegun 26.7.3 and
26.7.4), inverted by bisection, so no statistics package is needed. One seed has no band (NaN).

Also the two numbers of the figures' tables: the *final value* of a run (the mean reward per
step over its last blocks) and the *episodes to reach a fraction of the final value* (the
first block at which the mean curve reaches it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Band", "band", "episodes_to_reach", "final_values", "t_critical", "t_two_sided"]


def t_two_sided(t: float, df: int) -> float:
    """``P(|T| <= t)`` for Student's t with ``df`` (integer >= 1) degrees of freedom."""
    if isinstance(df, bool) or int(df) != df or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df!r}")
    theta = math.atan(abs(t) / math.sqrt(df))
    s, c = math.sin(theta), math.cos(theta)
    if df % 2 == 1:  # A&S 26.7.3
        if df == 1:
            return 2.0 * theta / math.pi
        term, total = c, c
        for k in range(1, (df - 1) // 2):
            term *= c * c * (2 * k) / (2 * k + 1)
            total += term
        return 2.0 / math.pi * (theta + s * total)
    term, total = 1.0, 1.0  # A&S 26.7.4
    for k in range(1, df // 2):
        term *= c * c * (2 * k - 1) / (2 * k)
        total += term
    return s * total


def t_critical(df: int, confidence: float = 0.95) -> float:
    """The ``t`` with ``P(|T| <= t) = confidence`` (two-sided quantile), ``df`` >= 1."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    low, high = 0.0, 1.0
    while t_two_sided(high, df) < confidence:
        low, high = high, 2.0 * high
    for _ in range(200):
        mid = 0.5 * (low + high)
        if t_two_sided(mid, df) < confidence:
            low = mid
        else:
            high = mid
        if high - low <= 1e-12 * high:
            break
    return 0.5 * (low + high)


@dataclass(frozen=True)
class Band:
    """Mean over seeds and its two-sided confidence interval, per point (1-D arrays)."""

    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n: int
    """Number of seeds."""


def band(values: np.ndarray, confidence: float = 0.95) -> Band:
    """The t interval of the mean over axis 0 of ``values`` (seeds x points, or seeds)."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[0] < 1:
        raise ValueError(
            f"values must be (seeds,) or (seeds, points) with seeds >= 1, got {x.shape}"
        )
    mean = x.mean(axis=0)
    n = x.shape[0]
    if n < 2:
        half = np.full_like(mean, np.nan)
    else:
        half = t_critical(n - 1, confidence) * x.std(axis=0, ddof=1) / math.sqrt(n)
    return Band(mean=mean, low=mean - half, high=mean + half, n=n)


def final_values(curves: np.ndarray, blocks: int) -> np.ndarray:
    """Per seed: the mean of the last ``blocks`` points of its curve (seeds x points)."""
    c = np.asarray(curves, dtype=np.float64)
    if c.ndim != 2 or not 1 <= blocks <= c.shape[1]:
        raise ValueError(f"need (seeds, points) curves and 1 <= blocks <= points, got {c.shape}")
    return c[:, -blocks:].mean(axis=1)


def episodes_to_reach(
    mean_curve: np.ndarray, final: float, block: int, fraction: float = 0.9
) -> int | None:
    """Episodes until the mean curve (one point per ``block`` episodes) first reaches
    ``fraction * final``; ``None`` if it never does or ``final`` is not positive."""
    m = np.asarray(mean_curve, dtype=np.float64)
    if not (math.isfinite(final) and final > 0.0):
        return None
    hits = np.flatnonzero(m >= fraction * final)
    return None if hits.size == 0 else int(hits[0] + 1) * block
