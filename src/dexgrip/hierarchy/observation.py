"""The high-level state of the paper's section IV.B: height x where the target point faces.

From the IR height and the IMU's Euler angles (through the rotation matrix of eq. (2)):

- **height** (3): ``down`` (height < ``lift_height``: on the seat), ``medium`` (held at a good
  manipulation height), ``high`` (above ``high_height``: the grasp is getting unstable).
- **orientation** (11): the target point (logo, ball +z) is turned into world coordinates with
  eq. (2). If it is within ``top_tolerance`` of straight up it is *on top*, split further by
  the heading of the logo (the heading mark, ball +x, seen from above, against the wanted
  heading): ``top_ok`` (within ``heading_tolerance``), ``top_ccw`` (turned anticlockwise past
  the tolerance: needs ``rotate_right``), ``top_cw`` (needs ``rotate_left``). Otherwise it is in
  quadrant 1-4 by the direction it faces, quadrant q being the side that high-level action
  q + 1 turns up: 1 = +y (rotate_x_pos), 2 = -x (rotate_y_pos), 3 = -y (rotate_x_neg),
  4 = +x (rotate_y_neg); quadrant boundaries are the diagonals. Each quadrant is split by the
  hemisphere: ``q1_low`` (target below the equator) and ``q1_high``. The paper has the four
  quadrants only; without the split, turning a target up from far below looks like a
  self-loop (it stays in its quadrant for longer than an option runs), and learning
  prefers detours.

The quadrants can have hysteresis too (``quadrant_margin``, default 0 = off): the target
then leaves its quadrant only once its azimuth is ``quadrant_margin`` degrees past the
diagonal boundary. Near a diagonal the tilt that turns the target up changes after every
cycle without it. A switch between an x and a y tilt can waste a cycle: the first cycle of a
tilt after another one may turn the ball little (``docs/skills.md``, "Spin-up"). The
margin helps the hand-coded high level but not the learned one, so it is off by default
(``docs/log/2026-12-13-design-measurements.md``).

State index = ``height * 11 + orientation``: 33 states. The on-top and heading-ok states have
hysteresis (a Schmitt trigger): they are entered only ``margin`` degrees inside the goal's
tolerance and left only outside it. An option that ends on a state change then stops well
inside the goal region, and the next option's first wobble (a z twist tilts the ball by a few
degrees) does not throw the target out of the state again. The goal (success) is the
``top_ok`` state with the ball held: the reading must be ``margin`` degrees inside both
tolerances, so sensor noise, IMU latency and yaw drift smaller than the margin cannot declare
a success whose true orientation is outside the tolerances. The height has hysteresis too: a
held ball counts as ``down`` only below ``lift_height - height_margin``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dexgrip.constants import DEFAULT_SCENE, IR_READINGS
from dexgrip.rotations import euler_to_matrix

HEIGHT_STATES: tuple[str, ...] = ("down", "medium", "high")
ORIENTATION_STATES: tuple[str, ...] = (
    "q1_low",
    "q2_low",
    "q3_low",
    "q4_low",
    "q1_high",
    "q2_high",
    "q3_high",
    "q4_high",
    "top_ok",
    "top_ccw",
    "top_cw",
)
N_STATES = len(HEIGHT_STATES) * len(ORIENTATION_STATES)


@dataclass(frozen=True)
class HighLevelState:
    """One high-level reading (angles in degrees)."""

    height: str
    orientation: str
    elevation: float  # target point above the horizontal, deg (90 = on top)
    azimuth: float  # direction the target faces, deg from +x, anticlockwise
    heading_error: float  # heading mark against the wanted heading, deg in (-180, 180]

    @property
    def index(self) -> int:
        return HEIGHT_STATES.index(self.height) * len(ORIENTATION_STATES) + (
            ORIENTATION_STATES.index(self.orientation)
        )

    @property
    def on_top(self) -> bool:
        return self.orientation.startswith("top")

    @property
    def quadrant(self) -> int | None:
        """The target's quadrant, 1-4 (None: on top)."""
        return int(self.orientation[1]) if self.orientation.startswith("q") else None

    @property
    def held(self) -> bool:
        return self.height != "down"


@dataclass(frozen=True)
class HighLevelObserver:
    """Turns IR height and IMU Euler angles into a :class:`HighLevelState`.

    Attributes:
        lift_height: IR height (m) from which the ball counts as lifted (same as the skills').
        high_height: IR height (m) above which the ball is ``high``.
        top_tolerance: target within this angle of straight up counts as on top, deg.
        heading_tolerance: heading error allowed for the goal, deg.
        heading: wanted heading of the heading mark seen from above, deg from +x.
        margin: hysteresis (deg): the on-top and heading-ok states are entered this much
            inside the goal tolerances and left at the tolerances.
        quadrant_margin: hysteresis (deg) of the quadrants: the target stays in its quadrant
            until its azimuth is this far past the diagonal boundary (0: none; < 45).
        height_margin: hysteresis (m) of the height: a held ball is ``down`` only below
            ``lift_height - height_margin``.
    """

    lift_height: float = IR_READINGS[DEFAULT_SCENE].lift_height
    high_height: float = 0.100
    top_tolerance: float = 15.0
    heading_tolerance: float = 30.0
    heading: float = 0.0
    margin: float = 5.0
    quadrant_margin: float = 0.0
    height_margin: float = 0.0

    def __post_init__(self) -> None:
        if not (0 < self.lift_height < self.high_height):
            raise ValueError(
                f"need 0 < lift_height < high_height, got {self.lift_height}, {self.high_height}"
            )
        for name in ("top_tolerance", "heading_tolerance"):
            value = getattr(self, name)
            if not (self.margin < value < 180):
                raise ValueError(f"{name}={value} must be in (margin={self.margin}, 180) degrees")
        if self.margin < 0:
            raise ValueError(f"margin={self.margin} must be >= 0 degrees")
        if not (0 <= self.height_margin < self.lift_height):
            raise ValueError(f"height_margin={self.height_margin} must be in [0, lift_height) m")
        if not (0 <= self.quadrant_margin < 45):
            raise ValueError(f"quadrant_margin={self.quadrant_margin} must be in [0, 45) degrees")

    def observe(
        self, height: float, euler: ArrayLike, previous: HighLevelState | None = None
    ) -> HighLevelState:
        """The high-level state of an IR height (m) and IMU (roll, pitch, yaw) in radians.

        ``previous`` (the last state of the same episode) applies the hysteresis.
        """
        elevation, azimuth, heading_error = self.angles(euler_to_matrix(euler))
        was_held = previous is not None and previous.held
        if height < self.lift_height - (self.height_margin if was_held else 0.0):
            level = "down"
        elif height > self.high_height:
            level = "high"
        else:
            level = "medium"
        # the bands widen only for a ball that stays held: a success needs the goal entered
        # margin-deep with the ball in the hand, not kept from a moment it lay on the seat
        kept = previous if previous is not None and previous.held and level != "down" else None
        was_top = kept is not None and kept.on_top
        was_ok = kept is not None and kept.orientation == "top_ok"
        top_band = self.top_tolerance if was_top else self.top_tolerance - self.margin
        ok_band = self.heading_tolerance if was_ok else self.heading_tolerance - self.margin
        # the goal is entered only margin-deep in both bands: a twist from top_cw that tilts
        # the target out to the tolerance must not arrive at top_ok on the wide band
        goal_deep = was_ok or elevation >= 90.0 - (self.top_tolerance - self.margin)
        heading_ok = abs(heading_error) <= ok_band
        if elevation >= 90.0 - top_band and not (heading_ok and not goal_deep):
            if heading_ok:
                orientation = "top_ok"
            else:
                orientation = "top_ccw" if heading_error > 0 else "top_cw"
        else:
            quadrant = _quadrant(azimuth)
            if self.quadrant_margin > 0 and previous is not None and previous.quadrant is not None:
                before = previous.quadrant
                centre = 90.0 * (before % 4)  # the azimuth quadrant ``before`` faces
                if abs(_wrap(azimuth - centre)) < 45.0 + self.quadrant_margin:
                    quadrant = before
            orientation = f"q{quadrant}_{'high' if elevation >= 0 else 'low'}"
        return HighLevelState(level, orientation, elevation, azimuth, heading_error)

    def angles(self, rotation: np.ndarray) -> tuple[float, float, float]:
        """Target elevation, target azimuth and heading error (deg) of a ball rotation matrix
        (ball to world, eq. (2))."""
        target = rotation[:, 2]  # the logo (ball +z) in world coordinates
        mark = rotation[:, 0]  # the heading mark (ball +x)
        elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(target[2])))))
        azimuth = math.degrees(math.atan2(float(target[1]), float(target[0])))
        heading_error = _wrap(
            math.degrees(math.atan2(float(mark[1]), float(mark[0]))) - self.heading
        )
        return elevation, azimuth, heading_error

    def success(self, state: HighLevelState) -> bool:
        """The ball held in the ``top_ok`` state with target and heading read at least
        ``margin`` inside the tolerances (the state itself holds out to the tolerances)."""
        return (
            state.held
            and state.orientation == "top_ok"
            and state.elevation >= 90.0 - (self.top_tolerance - self.margin)
            and abs(state.heading_error) <= self.heading_tolerance - self.margin
        )

    def within_tolerances(self, elevation: float, heading_error: float) -> bool:
        """Whether a (true) target elevation and heading error, deg, meet the task's goal."""
        return elevation >= 90.0 - self.top_tolerance and abs(heading_error) <= (
            self.heading_tolerance
        )


def _quadrant(azimuth: float) -> int:
    """Quadrant 1 (+y), 2 (-x), 3 (-y), 4 (+x) of a direction's azimuth in degrees."""
    shifted = (azimuth - 45.0) % 360.0  # 0 at the q4/q1 boundary
    return int(shifted // 90.0) % 4 + 1


def _wrap(angle: float) -> float:
    """Angle in degrees wrapped to (-180, 180]."""
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def finite_euler(euler: ArrayLike, last_valid: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """The Euler angles, or the last valid ones if the IMU sent NaN/inf (and True if so)."""
    e = np.asarray(euler, dtype=np.float64)
    if e.shape == (3,) and np.isfinite(e).all():
        return e, False
    if last_valid is None:
        return np.zeros(3), True
    return last_valid, True
