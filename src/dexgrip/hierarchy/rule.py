"""A hand-coded high-level policy: the baseline the learned high level is measured against.

Lift when the ball is down; otherwise turn the target's quadrant up (quadrant q -> high-level
action q + 1, the paper's actions 2-5); on top, turn about the vertical towards the wanted
heading. :class:`ExploringRulePolicy` is the rule with random options mixed in: it chooses in
the trials that qualify learned skills (:mod:`dexgrip.training.qualify`) and in the task starts
of skill training.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.hierarchy.observation import HEIGHT_STATES, ORIENTATION_STATES

_TOP_ACTIONS = {
    "top_ccw": SKILLS.index("rotate_right"),
    "top_cw": SKILLS.index("rotate_left"),
    "top_ok": SKILLS.index("rotate_right"),  # only seen with the ball down or at the goal
}


class QuadrantRulePolicy:
    """``act(obs, greedy=True)`` over ``OrientEnv`` observations (never learns)."""

    def act(self, obs: Any, greedy: bool = True, action_mask: Any = None) -> int:
        height = HEIGHT_STATES[int(obs) // len(ORIENTATION_STATES)]
        orientation = ORIENTATION_STATES[int(obs) % len(ORIENTATION_STATES)]
        if height == "down":
            return SKILLS.index("lift")
        if orientation in _TOP_ACTIONS:
            return _TOP_ACTIONS[orientation]
        return int(orientation[1])  # "q3_low" -> 3 = rotate_x_neg


class ExploringRulePolicy:
    """The rule policy, but with probability ``explore`` a random option that can start."""

    def __init__(self, explore: float, seed: int) -> None:
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"explore={explore!r} must be in [0, 1]")
        self.explore = float(explore)
        self.rule = QuadrantRulePolicy()
        self.rng = np.random.default_rng(seed)

    def act(self, obs: Any, greedy: bool = True, action_mask: Any = None) -> int:
        if self.explore and self.rng.random() < self.explore:
            allowed = np.arange(len(SKILLS))
            if action_mask is not None:
                allowed = np.flatnonzero(np.asarray(action_mask))
            return int(self.rng.choice(allowed))
        return self.rule.act(obs)
