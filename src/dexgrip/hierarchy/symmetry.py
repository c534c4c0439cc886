"""The mirror symmetry of the high-level task, for agents that learn a model of it.

The gripper's four fingers sit crosswise and the hand-coded gaits come in mirror pairs, so
the task looks the same in a mirror whose plane is vertical, contains a finger pair and contains
the wanted heading (the goal must map onto itself). For the default heading 0 (heading mark
towards +x) that is the x-z plane (y -> -y):

- quadrants 1 (+y) and 3 (-y) swap, 2 and 4 map to themselves, heights and elevations stay;
- the heading error changes sign, so ``top_ccw`` and ``top_cw`` swap and ``top_ok`` stays;
- ``rotate_x_pos`` and ``rotate_x_neg`` swap (each turns the other's quadrant up), so do
  ``rotate_right`` and ``rotate_left``; ``lift``, ``lower`` and the y tilts map to themselves.

For heading 90 or 270 the mirror is the y-z plane (quadrants 2 and 4 and the y tilts swap). For
other headings there is none. Measured on the default model: every hand-coded gait, started
from mirrored ball orientations, ends in the mirrored high-level state
(``tests/hierarchy/test_symmetry.py``). A learned skill's table is not a mirror image of its
partner's, so its transitions are not shared (``Symmetry.shared``); the state and action
permutations still hold for the initiation sets.

:class:`~dexgrip.agents.smdp.SMDPDynaQ` uses it to count each transition of a hand-coded
option also as a sample of its mirror image (``[orient] symmetry``, ``docs/results.md``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dexgrip.agents.smdp import Symmetry
from dexgrip.constants import SKILLS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy.observation import HEIGHT_STATES, ORIENTATION_STATES, HighLevelObserver
from dexgrip.hierarchy.options import Option, OptionSet

#: (quadrant pair, tilt pair) swapped by the mirror of a heading (mod 180 deg)
_MIRRORS = {
    0: (("q1", "q3"), ("rotate_x_pos", "rotate_x_neg")),
    90: (("q2", "q4"), ("rotate_y_pos", "rotate_y_neg")),
}


def mirror_symmetry(observer: HighLevelObserver, option_set: OptionSet) -> Symmetry | None:
    """The mirror of the task with this goal and these options, or ``None`` when the wanted
    heading lies on no mirror plane of the gripper or an option and its image start in
    different states."""
    heading = observer.heading % 180.0
    key = next((k for k in _MIRRORS if math.isclose(heading, k, abs_tol=1e-9)), None)
    if key is None:
        return None
    (qa, qb), (ta, tb) = _MIRRORS[key]
    swap = {qa: qb, qb: qa, "top_ccw": "top_cw", "top_cw": "top_ccw"}

    def mirrored(o: str) -> str:  # "q1_low" -> "q3_low", "top_ccw" -> "top_cw"
        return swap.get(o) or swap.get(o[:2], o[:2]) + o[2:]

    n = len(ORIENTATION_STATES)
    states = np.array(
        [
            h * n + ORIENTATION_STATES.index(mirrored(o))
            for h in range(len(HEIGHT_STATES))
            for o in ORIENTATION_STATES
        ]
    )
    names = {ta: tb, tb: ta, "rotate_right": "rotate_left", "rotate_left": "rotate_right"}
    actions = np.array([SKILLS.index(names.get(s, s)) for s in SKILLS])
    options = list(option_set)
    shared = np.zeros(len(SKILLS), dtype=bool)
    for a, b in enumerate(actions):
        mine, image = _settings(options[a]), _settings(options[b])
        if mine["initiation"] != image["initiation"]:
            return None  # the initiation sets themselves are not mirrored
        shared[a] = (
            mine == image
            and isinstance(options[a].policy, HandCodedSkill)
            and isinstance(options[b].policy, HandCodedSkill)
        )
    return Symmetry(states=states, actions=actions, shared=shared)


def _settings(option: Option) -> dict[str, object]:
    """An option's termination and initiation settings (all but skill, policy and source)."""
    return {
        f.name: getattr(option, f.name)
        for f in dataclasses.fields(option)
        if f.name not in ("skill", "policy", "source")
    }
