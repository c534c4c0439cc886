"""The paper's 49 finger-pair actions and how they move the 12 actors.

An action is a pair ``(i, j)``: ``i`` for finger pair 1 (fingers 1 & 3), ``j`` for pair 2
(fingers 2 & 4), each one of the seven basic moves below. The Discrete(49) index is
``7 * (i - 1) + (j - 1)``, so index 0 is (1, 1) and index 48 is (7, 7), pause-pause.

| move | name | actor | level change |
| --- | --- | --- | --- |
| 1 | left | 1 lateral | +1 |
| 2 | right | 1 lateral | -1 |
| 3 | forward | 2 swing | +1 |
| 4 | backward | 2 swing | -1 |
| 5 | bend | 3 bend | +1 |
| 6 | stretch | 3 bend | -1 |
| 7 | pause | - | 0 |

Both fingers of a pair move the same actor at once, mirrored: forward/backward and
bend/stretch are the same finger-local motion on both (towards or away from the centre).
For left/right the mirroring is a choice, :data:`LateralMode`:

- ``"twist"``: both fingers get the same finger-local left/right. Because the two fingers face
  each other, their tips then move in opposite world directions: the pair twists the ball about
  the vertical axis. The hand stays symmetric under a half turn about z, so no sequence of such
  actions can tilt a centred ball about x or y.
- ``"shift"``: the second finger of the pair gets the opposite finger-local command, so both
  tips move the same way in the world (a reflection). With the tips below the equator the pair
  then rolls the ball about the pair's own axis (pair 1: x, pair 2: y), but cannot twist it.

Neither convention alone gives all eight skills, so each skill chooses one per pair
(:mod:`dexgrip.envs.skills`); the 49-action interface is the same for all.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dexgrip.constants import FINGER_PAIRS, N_ACTORS, actor_index

N_MOVES = 7
N_ACTIONS = N_MOVES * N_MOVES
MOVE_NAMES: tuple[str, ...] = ("left", "right", "forward", "backward", "bend", "stretch", "pause")
#: (actor kind, level change) of moves 1-6; move 7 (pause) changes nothing.
MOVE_EFFECTS: tuple[tuple[str, int], ...] = (
    ("lateral", +1),
    ("lateral", -1),
    ("swing", +1),
    ("swing", -1),
    ("bend", +1),
    ("bend", -1),
)
PAUSE = 7

LateralMode = Literal["twist", "shift"]
LATERAL_MODES: tuple[str, ...] = ("twist", "shift")


def pair_to_action(i: int, j: int) -> int:
    """Discrete index of the action ``(i, j)``, moves numbered 1-7 as in the paper."""
    for name, move in (("i", i), ("j", j)):
        if not (isinstance(move, (int, np.integer)) and 1 <= move <= N_MOVES):
            raise ValueError(f"move {name}={move!r} must be an integer 1..{N_MOVES}")
    return (int(i) - 1) * N_MOVES + (int(j) - 1)


#: The action that moves no actor: (7, 7), pause / pause.
PAUSE_ACTION = (N_MOVES - 1) * N_MOVES + (N_MOVES - 1)


def action_to_pair(action: int) -> tuple[int, int]:
    """``(i, j)`` of a Discrete(49) index."""
    if not (isinstance(action, (int, np.integer)) and 0 <= action < N_ACTIONS):
        raise ValueError(f"action {action!r} is not in Discrete({N_ACTIONS}) (0..{N_ACTIONS - 1})")
    return int(action) // N_MOVES + 1, int(action) % N_MOVES + 1


def action_name(action: int) -> str:
    """Readable name, e.g. ``action_name(pair_to_action(3, 7)) == '(3,7) forward/pause'``."""
    i, j = action_to_pair(action)
    return f"({i},{j}) {MOVE_NAMES[i - 1]}/{MOVE_NAMES[j - 1]}"


@dataclass(frozen=True)
class ActionMapping:
    """How the 49 actions move the 12 actors' levels, given each pair's left/right convention.

    Attributes:
        pair1: lateral convention of pair 1 (fingers 1 & 3), ``"twist"`` or ``"shift"``.
        pair2: lateral convention of pair 2 (fingers 2 & 4).
    """

    pair1: LateralMode = "twist"
    pair2: LateralMode = "twist"

    def __post_init__(self) -> None:
        for name in ("pair1", "pair2"):
            if getattr(self, name) not in LATERAL_MODES:
                raise ValueError(
                    f"{name}={getattr(self, name)!r} is not a lateral mode; use one of "
                    f"{LATERAL_MODES}"
                )

    @cached_property
    def deltas(self) -> NDArray[np.int8]:
        """(49, 12) level change of every actor for every action (-1, 0 or +1)."""
        table = np.zeros((N_ACTIONS, N_ACTORS), dtype=np.int8)
        for action in range(N_ACTIONS):
            for pair, move in enumerate(action_to_pair(action)):
                table[action] += self._pair_delta(pair, move)
        table.setflags(write=False)
        return table

    def _pair_delta(self, pair: int, move: int) -> NDArray[np.int8]:
        delta = np.zeros(N_ACTORS, dtype=np.int8)
        if move == PAUSE:
            return delta
        kind, change = MOVE_EFFECTS[move - 1]
        mode = (self.pair1, self.pair2)[pair]
        first, second = FINGER_PAIRS[pair]
        delta[actor_index(first, kind)] = change
        mirrored = -change if (kind == "lateral" and mode == "shift") else change
        delta[actor_index(second, kind)] = mirrored
        return delta
