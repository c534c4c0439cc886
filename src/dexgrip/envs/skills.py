"""The eight low-level skills: what each rewards, where it starts, its default mirroring.

| # | skill | progress delta (per step) | axis | start | lateral modes (pair 1, pair 2) |
| --- | --- | --- | --- | --- | --- |
| 1 | `lift` | height gain, mm | - | `rest` | twist, twist |
| 2 | `rotate_x_pos` | rotation about +x, deg (quadrant 1 up) | +x | `grasp` | shift, twist |
| 3 | `rotate_y_pos` | rotation about +y, deg (quadrant 2 up) | +y | `grasp` | twist, shift |
| 4 | `rotate_x_neg` | rotation about -x, deg (quadrant 3 up) | -x | `grasp` | shift, twist |
| 5 | `rotate_y_neg` | rotation about -y, deg (quadrant 4 up) | -y | `grasp` | twist, shift |
| 6 | `rotate_right` | about -z, deg (clockwise from above) | -z | `grasp` | twist, twist |
| 7 | `rotate_left` | about +z, deg (anticlockwise) | +z | `grasp` | twist, twist |
| 8 | `lower` | controlled descent, mm | - | `grasp` | twist, twist |

Why these modes: pair 1 sits on the x axis, so its tips move along y when they go left or
right; in ``shift`` mode both move the same way and roll the ball about x. Pair 2 likewise rolls
it about y. The z rotations need ``twist`` (opposite tips move oppositely); lifting and
lowering use no left/right at all. See :mod:`dexgrip.envs.actions` for the symmetry argument.

Quadrants: quadrant q is the side of the ball that skill q+1 turns up: quadrant 1 faces +y
(rotate_x_pos lifts it), 2 faces -x, 3 faces -y, 4 faces +x.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dexgrip.constants import SKILLS
from dexgrip.envs.actions import ActionMapping


@dataclass(frozen=True)
class SkillSpec:
    """What one skill rewards and where it starts."""

    name: str
    kind: Literal["rotate", "lift", "lower"]
    axis: tuple[float, float, float] | None  # world axis of the rotation skills
    start: str  # posture
    mapping: ActionMapping


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _neg(axis: tuple[float, float, float]) -> tuple[float, float, float]:
    return (-axis[0], -axis[1], -axis[2])


TWIST = ActionMapping("twist", "twist")
ROLL_X = ActionMapping("shift", "twist")
ROLL_Y = ActionMapping("twist", "shift")

SKILL_SPECS: dict[str, SkillSpec] = {
    "lift": SkillSpec("lift", "lift", None, "rest", TWIST),
    "rotate_x_pos": SkillSpec("rotate_x_pos", "rotate", _X, "grasp", ROLL_X),
    "rotate_y_pos": SkillSpec("rotate_y_pos", "rotate", _Y, "grasp", ROLL_Y),
    "rotate_x_neg": SkillSpec("rotate_x_neg", "rotate", _neg(_X), "grasp", ROLL_X),
    "rotate_y_neg": SkillSpec("rotate_y_neg", "rotate", _neg(_Y), "grasp", ROLL_Y),
    "rotate_right": SkillSpec("rotate_right", "rotate", _neg(_Z), "grasp", TWIST),
    "rotate_left": SkillSpec("rotate_left", "rotate", _Z, "grasp", TWIST),
    "lower": SkillSpec("lower", "lower", None, "grasp", TWIST),
}


#: The six rotation skills, in the paper's order.
ROTATIONS: tuple[str, ...] = tuple(s for s in SKILLS if SKILL_SPECS[s].kind == "rotate")


def skill_spec(name: str) -> SkillSpec:
    """The spec of a skill; ``ValueError`` listing the valid names otherwise."""
    try:
        return SKILL_SPECS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown skill {name!r}; choose one of {SKILLS}") from None


def skill_axis(name: str) -> np.ndarray | None:
    """Unit world axis of a rotation skill, None for lift/lower."""
    axis = skill_spec(name).axis
    return None if axis is None else np.asarray(axis)
