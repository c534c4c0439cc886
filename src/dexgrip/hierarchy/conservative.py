"""Safe policy improvement over a hand-coded gait, for a learned option.

Off its gait's cycle a learned skill's greedy action may rest on a single update. Safe policy
improvement with baseline bootstrapping (SPIBB, Laroche, Trichelair & Tachet des Combes, ICML
2019) keeps the baseline's choice wherever the data is thin. With a deterministic baseline (the
gait) its Pi_b-SPIBB policy is, in each state:

- the gait's action where the learner took it fewer than ``min_visits`` times there (the
  baseline's probability stays on a pair the data cannot judge);
- otherwise the best-valued action among those taken at least ``min_visits`` times there
  (ties go to the gait's action, then to the lowest index).

So a policy whose data never supports a change is the gait itself, action for action.

The values are the learner's own, not those of a SPIBB policy iteration on a model of the
data. Where they favour a loop off the gait whose pairs are all well counted, the option would
repeat it until ``max_steps``. :class:`SafeImprovement` therefore leaves the gait at most once
from each commanded posture in a run of the option: at commanded levels it already left the
gait from, it takes the gait's action.

The gait is open-loop (:class:`~dexgrip.envs.scripted.HandCodedSkill` counts its steps).
:class:`GaitBaseline` makes it a policy of the commanded levels, so that it still has an answer
after the option left the gait: while the option has followed the gait, the gait's next action;
after a change, the gait's action at the first phase of its cycle with the same commanded
levels (and the gait goes on from there), and where no phase has them, the step towards the
levels at the end of the gait's prefix and first cycle from where this run started
(:func:`~dexgrip.hierarchy.homing.homing_action`; the start levels for the closed cycles of
the rotations, the end of the lift or the descent for ``lift`` and ``lower``).
"""

from __future__ import annotations

import numpy as np

from dexgrip.constants import N_ACTORS
from dexgrip.envs.actions import PAUSE_ACTION
from dexgrip.envs.levels import N_LEVELS
from dexgrip.envs.scripted import SCRIPTS
from dexgrip.envs.skills import skill_spec
from dexgrip.hierarchy.homing import homing_action

__all__ = ["GaitBaseline", "SafeImprovement", "spibb_action"]


def spibb_action(q: np.ndarray, visits: np.ndarray, baseline: int, min_visits: int) -> int:
    """The Pi_b-SPIBB choice in one state: ``baseline`` unless it was taken at least
    ``min_visits`` times, else the best ``q`` among the actions taken that often (``q``,
    ``visits``: one value and one count per action)."""
    if min_visits < 1:
        raise ValueError(f"min_visits={min_visits!r} must be >= 1 (0: no baseline at all)")
    if visits[baseline] < min_visits:
        return int(baseline)
    supported = np.asarray(visits) >= min_visits
    best = np.max(q[supported])
    if q[baseline] >= best:
        return int(baseline)
    return int(np.flatnonzero(supported & (q == best))[0])


class GaitBaseline:
    """A skill's hand-coded gait as a policy of the commanded levels (module docstring).

    Call :meth:`reset` when the option starts, :meth:`action` for the gait's choice at the
    current commanded levels, then :meth:`advance` with the action the option took.
    """

    def __init__(self, skill: str) -> None:
        self.skill = skill
        self.script = SCRIPTS[skill]
        self.deltas = skill_spec(skill).mapping.deltas.astype(np.int64)
        self._n_phases = len(self.script.prefix) + len(self.script.cycle)
        self.reset()

    def reset(self) -> None:
        """Forget the last run: the next :meth:`action` starts the gait from its first step."""
        self._phase: int | None = 0
        self._levels: np.ndarray | None = None  # commanded levels before each phase, then end

    def action(self, commanded: np.ndarray) -> int:
        """The gait's action at ``commanded`` levels (12 values in ``0..4``)."""
        commanded = np.asarray(commanded, dtype=np.int64)
        if self._levels is None:
            self._levels = self._rollout(commanded)
        phase = self._phase if self._phase is not None else self._find(commanded)
        if phase is not None:
            return self.script.action(phase)
        step = homing_action(commanded, self._levels[-1], self.deltas)
        return PAUSE_ACTION if step is None else step

    def advance(self, commanded: np.ndarray, taken: int) -> None:
        """Note that the option took ``taken`` at ``commanded``: the gait goes on in phase if it
        was the gait's action there, and loses its phase otherwise."""
        commanded = np.asarray(commanded, dtype=np.int64)
        phase = self._phase if self._phase is not None else self._find(commanded)
        if phase is not None and taken == self.script.action(phase):
            self._phase = phase + 1 if phase + 1 < self._n_phases else len(self.script.prefix)
        else:
            self._phase = None

    def _rollout(self, start: np.ndarray) -> np.ndarray:
        """Commanded levels before each phase of prefix and one cycle from ``start``, then
        after them (rows; clipped to the level range as the env does)."""
        rows = [start]
        for phase in range(self._n_phases):
            step = self.deltas[self.script.action(phase)]
            rows.append(np.clip(rows[-1] + step, 0, N_LEVELS - 1))
        return np.stack(rows)

    def _find(self, commanded: np.ndarray) -> int | None:
        """The first phase whose commanded levels are ``commanded``, or None."""
        assert self._levels is not None
        hits = np.flatnonzero((self._levels[:-1] == commanded).all(axis=1))
        return int(hits[0]) if hits.size else None


class SafeImprovement:
    """The per-run choice of a learned option with ``min_visits``: :func:`spibb_action` with
    the :class:`GaitBaseline` of ``skill``, leaving the gait at most once from each commanded
    posture in a run (module docstring). Call :meth:`reset` when the option starts."""

    def __init__(self, skill: str, min_visits: int) -> None:
        if min_visits < 1:
            raise ValueError(f"min_visits={min_visits!r} must be >= 1 (0: no baseline at all)")
        self.min_visits = int(min_visits)
        self.gait = GaitBaseline(skill)
        self._left_from: set[bytes] = set()

    def reset(self) -> None:
        self.gait.reset()
        self._left_from.clear()

    def choose(self, obs: np.ndarray, q: np.ndarray, visits: np.ndarray) -> int:
        """The action in ``obs`` (measured then commanded levels, then any others), given the
        agent's values ``q`` and visit counts ``visits`` there."""
        commanded = obs[N_ACTORS : 2 * N_ACTORS]
        gait = self.gait.action(commanded)
        key = np.asarray(commanded, dtype=np.int8).tobytes()
        action = gait if key in self._left_from else spibb_action(q, visits, gait, self.min_visits)
        if action != gait:
            self._left_from.add(key)
        self.gait.advance(commanded, action)
        return action
