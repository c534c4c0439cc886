"""The paper's 5-level grid over each actor's range (5^12 low-level states)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

N_LEVELS = 5


@dataclass(frozen=True)
class LevelGrid:
    """``n_levels`` evenly spaced targets from ``low`` to ``high`` for each actor (radians).

    Level 0 is the low end of the range, level ``n_levels - 1`` the high end. A move past an
    end saturates: the actor stays at its end level (the move acts as a pause for it).
    """

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    n_levels: int = N_LEVELS

    def __post_init__(self) -> None:
        if self.n_levels < 2:
            raise ValueError(f"n_levels={self.n_levels} must be >= 2")
        low = np.asarray(self.low, dtype=np.float64)
        high = np.asarray(self.high, dtype=np.float64)
        if low.shape != high.shape or not np.all(high > low):
            raise ValueError("low and high must have the same shape with high > low")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "step", (high - low) / (self.n_levels - 1))
        object.__setattr__(self, "_mid", (high + low) / 2)
        object.__setattr__(self, "_half", (high - low) / 2)

    #: Radians between neighbouring levels, per actor (set from low/high).
    step: NDArray[np.float64] = field(init=False, repr=False)
    _mid: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _half: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def targets(self, levels: ArrayLike) -> NDArray[np.float64]:
        """Actor targets (radians) of integer levels."""
        return self.low + np.asarray(levels) * self.step

    def nearest(self, positions: ArrayLike) -> NDArray[np.int64]:
        """The level nearest to each measured position (clipped to the grid)."""
        idx = np.rint((np.asarray(positions) - self.low) / self.step).astype(np.int64)
        return np.minimum(np.maximum(idx, 0), self.n_levels - 1)

    def normalise(self, positions: ArrayLike) -> NDArray[np.float32]:
        """Positions mapped linearly to [-1, 1] over each range (clipped)."""
        scaled = (np.asarray(positions) - self._mid) / self._half
        return np.minimum(np.maximum(scaled, -1.0), 1.0).astype(np.float32)
