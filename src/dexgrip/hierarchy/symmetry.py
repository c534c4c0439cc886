"""The mirror symmetry of the high-level task, for agents that learn a model of it.

The gripper's four fingers sit crosswise, the hand-coded gaits come in mirror pairs, and the
seat's three pads (one at +x, two at -x, +-y; ``models/festo_seat.xml``) are symmetric about
the x-z plane. So the task looks the same in the mirror of that plane (y -> -y) if the wanted
heading lies in it too (0 or 180 deg; the goal must map onto itself):

- quadrants 1 (+y) and 3 (-y) swap, 2 and 4 map to themselves, heights and elevations stay;
- the heading error changes sign, so ``top_ccw`` and ``top_cw`` swap and ``top_ok`` stays;
- ``rotate_x_pos`` and ``rotate_x_neg`` swap (each turns the other's quadrant up), so do
  ``rotate_right`` and ``rotate_left``; ``lift``, ``lower`` and the y tilts map to themselves.

The y-z plane is no mirror of the seat, so other headings (90 deg among them) have none.
Every hand-coded gait, started from mirrored ball orientations, ends in the mirrored
high-level state (``tests/hierarchy/test_symmetry.py``).

The mirror needs every option to be a hand-coded gait. A learned table maps finger levels to
actions with no regard for the mirror: it plays the same actions whatever the ball's
orientation, and where those are not their own mirror images (a lateral move) the two sides
diverge. Such strays can be rare, and a sampled check cannot rule them out, so an option set
with any learned option has no symmetry here. The measurements behind this rule are in
``docs/log/2026-12-13-design-measurements.md``.

:class:`~dexgrip.agents.smdp.SMDPDynaQ` uses it to count each transition also as a sample of
its mirror image (``[orient] symmetry``, ``docs/cli.md``).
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

#: what the x-z mirror swaps: quadrant prefixes and on-top states; options
_SWAPPED_ORIENTATIONS = {"q1": "q3", "q3": "q1", "top_ccw": "top_cw", "top_cw": "top_ccw"}
_SWAPPED_OPTIONS = {
    "rotate_x_pos": "rotate_x_neg",
    "rotate_x_neg": "rotate_x_pos",
    "rotate_right": "rotate_left",
    "rotate_left": "rotate_right",
}


def mirror_symmetry(observer: HighLevelObserver, option_set: OptionSet) -> Symmetry | None:
    """The mirror of the task with this goal and these options, or ``None`` when the wanted
    heading lies on no mirror plane of the gripper, or an option is not a hand-coded gait
    with the same settings as its mirror image's."""
    heading = observer.heading % 180.0
    if not (math.isclose(heading, 0.0, abs_tol=1e-9) or math.isclose(heading, 180.0)):
        return None
    swap = _SWAPPED_ORIENTATIONS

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
    actions = np.array([SKILLS.index(_SWAPPED_OPTIONS.get(s, s)) for s in SKILLS])
    options = list(option_set)
    for a, b in enumerate(actions):
        if not (
            isinstance(options[a].policy, HandCodedSkill)
            and _settings(options[a]) == _settings(options[b])
        ):
            return None
    return Symmetry(states=states, actions=actions)


def _settings(option: Option) -> dict[str, object]:
    """An option's termination and initiation settings (all but skill, policy and source)."""
    return {
        f.name: getattr(option, f.name)
        for f in dataclasses.fields(option)
        if f.init and f.name not in ("skill", "policy", "source")
    }
