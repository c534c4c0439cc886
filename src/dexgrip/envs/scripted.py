"""Hand-coded policies for all eight skills: baselines, proofs of feasibility, initial policies.

Each policy is an open-loop sequence of finger-pair actions ``(i, j)``: a ``prefix`` played once,
then a ``cycle`` repeated. They were found by searching closed cycles (net level change zero):
the tilts for a large rotation per action on an ensemble of randomised grippers, the twists
for the fewest drops on grippers that broke the previous twist. They are the paper's
"hand-coded initial policies" of its future work. Their speeds and searches are in
``docs/skills.md``.

| skill | lateral modes | prefix | cycle |
| --- | --- | --- | --- |
| `lift` | twist, twist | bend x4, forward x3, stretch | pause |
| `rotate_x_pos` | shift, twist | - | (6,7) (2,4) (5,3) (1,6) (1,5) (2,7) |
| `rotate_y_pos` | twist, shift | - | (7,6) (4,2) (3,5) (6,1) (5,1) (7,2) |
| `rotate_x_neg` | shift, twist | - | (6,7) (1,4) (5,3) (2,6) (2,5) (1,7) |
| `rotate_y_neg` | twist, shift | - | (7,6) (4,1) (3,5) (6,2) (5,2) (7,1) |
| `rotate_right` | twist, twist | - | (6,7) (1,2) (7,6) (5,1) (2,7) (7,5) |
| `rotate_left` | twist, twist | - | (6,7) (2,1) (7,6) (5,2) (1,7) (7,5) |
| `lower` | twist, twist | bend, backward, bend, backward x2, stretch x4 | pause |

The x/y cycles stretch the rolling pair (its tips slide out from under the ball), shift it
sideways while the holding pair swings back, bend it back under the ball while the holding
pair swings forward, then shift it back in two strokes, so it carries the ball, while the
holding pair stretches and bends again: each cycle rolls the ball about the rolling pair's
axis. They were chosen over an ensemble of randomised grippers (``docs/skills.md``).

The z cycles let the pairs take turns: pair 1 loosens, then turns back while pair 2 twists;
pair 2 loosens, then turns back in the action that grips pair 1 again; pair 1 twists and pair
2 grips again. The previous twist turned pair 2 back two levels while both pairs were loose,
and dropped a ball whose centre of mass is off its centre (``docs/skills.md``).

Both were chosen by their results inside the high-level task (hand-coded high-level
policy), not only by their results in isolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexgrip.envs.actions import pair_to_action
from dexgrip.envs.skills import skill_spec

Pair = tuple[int, int]


@dataclass(frozen=True)
class Script:
    """An open-loop gait: ``prefix`` once, then ``cycle`` forever (finger-pair actions)."""

    prefix: tuple[Pair, ...]
    cycle: tuple[Pair, ...]

    def action(self, step: int) -> int:
        """Discrete action index at step ``step`` (0-based) of an episode."""
        if step < len(self.prefix):
            return pair_to_action(*self.prefix[step])
        return pair_to_action(*self.cycle[(step - len(self.prefix)) % len(self.cycle)])


def flip_lateral(cycle: tuple[Pair, ...]) -> tuple[Pair, ...]:
    """The mirror gait: left and right swapped on both pairs (turns the other way)."""
    swap = {1: 2, 2: 1}
    return tuple((swap.get(i, i), swap.get(j, j)) for i, j in cycle)


def undoes_itself(moves: tuple[int, ...] | list[int]) -> bool:
    """Whether one pair's moves (1-7) undo each other: as many left as right, forward as
    backward, bend as stretch (a closed cycle, short of saturation at the range ends)."""
    return all(moves.count(a) == moves.count(b) for a, b in ((1, 2), (3, 4), (5, 6)))


def tilt_scripts(roll_x_neg: tuple[Pair, ...], start: tuple[Pair, ...] = ()) -> dict[str, Script]:
    """All four tilt gaits from the ``rotate_x_neg`` cycle (and an optional closed ``start``
    cycle played once first): the y tilts swap the pairs' roles, the positive tilts are the
    mirror images."""
    for pair in (0, 1):
        if not undoes_itself([p[pair] for p in start]):
            raise ValueError(
                f"start cycle {start} is not closed: pair {pair + 1}'s moves must undo each other"
            )

    def swap(seq: tuple[Pair, ...]) -> tuple[Pair, ...]:
        return tuple((j, i) for i, j in seq)

    return {
        "rotate_x_pos": Script(flip_lateral(start), flip_lateral(roll_x_neg)),
        "rotate_y_pos": Script(flip_lateral(swap(start)), flip_lateral(swap(roll_x_neg))),
        "rotate_x_neg": Script(start, roll_x_neg),
        "rotate_y_neg": Script(swap(start), swap(roll_x_neg)),
    }


def twist_scripts(twist_left: tuple[Pair, ...]) -> dict[str, Script]:
    """Both z gaits from the ``rotate_left`` cycle (``rotate_right`` is its mirror image)."""
    return {
        "rotate_right": Script((), flip_lateral(twist_left)),
        "rotate_left": Script((), twist_left),
    }


SCRIPTS: dict[str, Script] = {
    "lift": Script(((5, 5),) * 4 + ((3, 3),) * 3 + ((6, 6),), ((7, 7),)),
    **tilt_scripts(((6, 7), (1, 4), (5, 3), (2, 6), (2, 5), (1, 7))),
    **twist_scripts(((6, 7), (2, 1), (7, 6), (5, 2), (1, 7), (7, 5))),
    "lower": Script(((5, 5), (4, 4), (5, 5), (4, 4), (4, 4)) + ((6, 6),) * 4, ((7, 7),)),
}


class HandCodedSkill:
    """A scripted policy with the agents' ``act(obs, greedy)`` interface.

    Call :meth:`reset` at the start of each episode (it counts steps; observations are
    ignored: the gait is open-loop).
    """

    def __init__(self, skill: str) -> None:
        skill_spec(skill)  # validates the name
        self.skill = skill
        self.script = SCRIPTS[skill]
        self._step = 0

    def reset(self) -> None:
        self._step = 0

    def act(self, obs: np.ndarray | None = None, greedy: bool = True) -> int:
        action = self.script.action(self._step)
        self._step += 1
        return action
