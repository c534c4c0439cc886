"""Names and counts of the gripper model, in one place.

Task code looks indices up by these names once, at construction; nothing else in the library
spells a joint, actuator, site or sensor name.

Fingers are numbered 1-4 counter-clockwise seen from above, at azimuth 0, 90, 180 and 270
degrees: finger 1 sits on the +x axis, finger 2 on +y, finger 3 on -x, finger 4 on -y.
Finger pair 1 is fingers 1 and 3 (facing each other along x), pair 2 is fingers 2 and 4
(along y). Each finger has three actors (the paper's numbering):

- actor 1, ``lateral``: left/right, a hinge about the finger's radial axis (tilts it sideways);
- actor 2, ``swing``: forward/backward, a hinge at the finger base about its tangential axis
  (forward = towards the centre);
- actor 3, ``bend``: bend/stretch, a hinge in the middle of the finger about its tangential
  axis (bend = tip towards the centre).
"""

from __future__ import annotations

from dataclasses import dataclass

N_FINGERS = 4
ACTORS_PER_FINGER = 3
N_ACTORS = N_FINGERS * ACTORS_PER_FINGER

#: Actor kinds in the paper's order (actor 1, 2, 3).
ACTOR_KINDS: tuple[str, ...] = ("lateral", "swing", "bend")

#: Finger azimuth on the base, degrees, counter-clockwise from +x.
FINGER_AZIMUTH_DEG: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)

#: Finger pairs (1-based finger numbers); pair 1 = fingers 1 & 3, pair 2 = fingers 2 & 4.
FINGER_PAIRS: tuple[tuple[int, int], ...] = ((1, 3), (2, 4))


def actor_name(finger: int, kind: str) -> str:
    """Joint / actuator name of one actor, e.g. ``actor_name(2, "bend") == "finger2_bend"``."""
    if finger not in range(1, N_FINGERS + 1):
        raise ValueError(f"finger {finger!r} is not one of 1..{N_FINGERS}")
    if kind not in ACTOR_KINDS:
        raise ValueError(f"actor kind {kind!r} is not one of {ACTOR_KINDS}")
    return f"finger{finger}_{kind}"


#: The 12 actors in the backend's order: finger-major, actor 1-3 within a finger.
ACTOR_NAMES: tuple[str, ...] = tuple(
    actor_name(f, k) for f in range(1, N_FINGERS + 1) for k in ACTOR_KINDS
)


def actor_index(finger: int, kind: str) -> int:
    """Index of an actor in :data:`ACTOR_NAMES` (0-based)."""
    return ACTOR_NAMES.index(actor_name(finger, kind))


# --- ball ------------------------------------------------------------------------------------
BALL_BODY = "ball"
BALL_JOINT = "ball_free"
BALL_GEOM = "ball_collision"
IMU_SITE = "imu"
LOGO_SITE = "logo"
HEADING_SITE = "heading_mark"

# --- sensors ---------------------------------------------------------------------------------
HEIGHT_SENSOR = "ir_height"
IMU_QUAT_SENSOR = "imu_quat"
IMU_GYRO_SENSOR = "imu_gyro"
IMU_ACCEL_SENSOR = "imu_accel"
ACTOR_POS_SENSOR_PREFIX = "encoder_"  # + actor name

# --- socket ----------------------------------------------------------------------------------
SOCKET_FLOOR_GEOM = "socket_floor"
SEAT_GEOM_PREFIX = "seat_"
FINGER_TIP_GEOM_SUFFIX = "_tip_collision"  # finger{k} + suffix

# --- files -----------------------------------------------------------------------------------
#: Scenes shipped in ``models/`` (name -> file).
SCENES: dict[str, str] = {
    "upright": "scene.xml",
    "top_mounted": "scene_top_mounted.xml",
}
DEFAULT_SCENE = "upright"


@dataclass(frozen=True)
class IrReadings:
    """How the infrared distance unit in the socket sees the ball in one scene.

    Every value is a reading (``GripperState.ball_height``, metres from the sensor to the
    ball's near side). "Past" a reading means further in the direction in which lifting moves
    the reading.

    Attributes:
        lift_sign: +1 where lifting raises the reading (upright: the sensor looks up at the
            ball from below), -1 where lifting lowers it (top mounted: the sensor looks down
            at a ball that hangs in the grasp).
        lift_height: the ball is lifted (in the hand) at readings past this.
        bottom_height: the ball is down on its seat or support at readings up to this
            (against the lifting direction).
        max_height: past this the sensor no longer sees the ball in the hand (lost).
    """

    lift_sign: int
    lift_height: float
    bottom_height: float
    max_height: float


#: Each scene's readings: the defaults of ``dexgrip/Skill-v0``'s thresholds
#: (``docs/skills.md`` shows how they were chosen). Hanging from a top-mounted gripper, the
#: ball cannot move past the sensor, so nothing is lost on the near side.
IR_READINGS: dict[str, IrReadings] = {
    "upright": IrReadings(lift_sign=1, lift_height=0.083, bottom_height=0.078, max_height=0.13),
    "top_mounted": IrReadings(lift_sign=-1, lift_height=0.06, bottom_height=0.11, max_height=0.0),
}

#: Postures every backend can reset to (keyframe names in the model).
POSTURES: tuple[str, ...] = ("rest", "grasp")
#: Where a high-level episode starts (``"mixed"``: either posture) and how it is rewarded
#: (``"per_option"``: -1 per high-level action, the paper; ``"per_step"``: -1 per low-level one).
ORIENT_STARTS: tuple[str, ...] = ("rest", "grasp", "mixed")
ORIENT_REWARDS: tuple[str, ...] = ("per_option", "per_step")

#: The eight skills = the paper's high-level actions 1-8, in order.
SKILLS: tuple[str, ...] = (
    "lift",
    "rotate_x_pos",
    "rotate_y_pos",
    "rotate_x_neg",
    "rotate_y_neg",
    "rotate_right",
    "rotate_left",
    "lower",
)

#: Frame size (width, height) in pixels of the envs' ``rgb_array`` renders and ``dexgrip render``.
VIDEO_SIZE: tuple[int, int] = (480, 360)

#: Seeds drawn for sub-episodes and backends lie in ``[0, SEED_BOUND)``.
SEED_BOUND = 2**31 - 1

#: Unit factors: millimetres per metre, milliseconds per second.
MM_PER_M = 1000.0
MS_PER_S = 1000.0

#: Seconds of gripper time per low-level action in the nominal simulation (the backend's
#: default control period; randomisation may draw longer ones).
CONTROL_PERIOD_S = 0.2
