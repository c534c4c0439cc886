"""Stepping commanded levels back to a posture, one level per actor and step."""

from __future__ import annotations

import numpy as np

from dexgrip.constants import ACTOR_KINDS, N_ACTORS
from dexgrip.envs.levels import N_LEVELS

__all__ = ["homing_action"]

#: Weight of a level left off home, per actor kind (lateral, swing, bend), by which
#: :func:`homing_action` breaks ties: it restores the grip (bend) first, then the swing.
_HOMING_WEIGHTS = np.tile([1.0, 1.1, 1.2], N_ACTORS // len(ACTOR_KINDS))


def homing_action(levels: np.ndarray, home: np.ndarray, deltas: np.ndarray) -> int | None:
    """The action that moves the commanded ``levels`` furthest towards ``home`` in one step
    (levels clipped to ``0..N_LEVELS - 1`` as the env does), or None when none gets closer.

    ``deltas``: the skill's ``(49, 12)`` level changes (``ActionMapping.deltas``). Each step
    lowers the distance by at least one level, so homing ends within ``N_ACTORS * (N_LEVELS -
    1)`` steps. Among actions that lower it equally, restoring a bend beats a swing, a swing
    beats a lateral level, and fewer moves beat more (a pair whose fingers are off in opposite
    ways stays put).
    """
    levels = np.asarray(levels, dtype=np.int64)
    home = np.asarray(home, dtype=np.int64)
    after = np.clip(levels + np.asarray(deltas, dtype=np.int64), 0, N_LEVELS - 1)
    distance = np.abs(after - home).sum(axis=1)
    if distance.min() >= np.abs(levels - home).sum():
        return None
    weighted = np.abs(after - home) @ _HOMING_WEIGHTS  # a bend left off weighs most
    weighted += 1e-3 * np.abs(after - levels).sum(axis=1)  # then: move as little as possible
    candidates = np.flatnonzero(distance == distance.min())
    return int(candidates[np.argmin(weighted[candidates])])
