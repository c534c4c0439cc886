"""The model's numbers as MuJoCo compiled them: one source for ``docs/model.md``.

:func:`model_facts` loads a shipped scene and reads every documented quantity from the
compiled :class:`mujoco.MjModel` (and the IR heights from a :class:`MujocoBackend` reset to
each keyframe), so a number in the docs is the number the simulation uses.
:func:`markdown_table` and :func:`sensor_table` render them; ``tools/model_table.py`` writes
them into ``docs/model.md`` and ``tests/test_model.py`` fails when the page is stale.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from dexgrip import constants as C
from dexgrip._paths import model_path
from dexgrip.backends.mujoco_backend import MujocoBackend
from dexgrip.backends.sensors import SENSOR_PROFILES, SensorProfile

Value = float | str | tuple[float, ...]

#: The gripper's rigid collision geoms (no tips, no ball, no world geoms), by name prefix.
_RIGID_PREFIXES = (C.SOCKET_FLOOR_GEOM, C.SEAT_GEOM_PREFIX)
_RIGID_SUFFIXES = ("_proximal_collision", "_distal_collision")


@dataclass(frozen=True)
class Fact:
    """One compiled quantity: what it is, its value, its unit and the MjModel field it is."""

    quantity: str
    value: Value
    unit: str
    source: str


def _one(values: Iterable[ArrayLike]) -> Value:
    """The common value of items that must be equal (all fingers, all actors).

    A vector value comes back as a tuple; items that differ raise, since the table has one
    row per quantity.
    """
    items = [tuple(float(x) for x in np.atleast_1d(v)) for v in values]
    if not items:
        return "-"
    distinct = sorted(set(items))
    if len(distinct) > 1:
        raise ValueError(f"expected one value, the model has {distinct}")
    value = distinct[0]
    return value[0] if len(value) == 1 else value


def _isotropic(values: np.ndarray) -> Value:
    """One number when all three are equal, else the three."""
    items = tuple(float(v) for v in values)
    return items[0] if len(set(items)) == 1 else items


def _enum_name(value: object) -> str:
    """``mjINT_IMPLICITFAST`` -> ``implicitfast``."""
    return str(getattr(value, "name", value)).split("_", 1)[1].lower()


def _geom_ids(m: mujoco.MjModel, names: Iterable[str]) -> list[int]:
    return [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]


def _collides(m: mujoco.MjModel, g: int) -> bool:
    return bool(m.geom_contype[g] or m.geom_conaffinity[g])


def rigid_geoms(m: mujoco.MjModel) -> list[int]:
    """Ids of the gripper's rigid collision geoms: socket floor, seat pads, finger links."""
    return [
        g
        for g in range(m.ngeom)
        if _collides(m, g)
        and (name := m.geom(g).name)
        and (name.startswith(_RIGID_PREFIXES) or name.endswith(_RIGID_SUFFIXES))
    ]


def world_geoms(m: mujoco.MjModel) -> list[int]:
    """Ids of the colliding geoms that are not the gripper's or the ball's (floor, support)."""
    gripper = set(rigid_geoms(m)) | set(tip_geoms(m)) | {m.geom(C.BALL_GEOM).id}
    return [g for g in range(m.ngeom) if _collides(m, g) and g not in gripper]


def tip_geoms(m: mujoco.MjModel) -> list[int]:
    """Ids of the four finger tips' collision geoms."""
    return _geom_ids(m, (f"finger{f}{C.FINGER_TIP_GEOM_SUFFIX}" for f in range(1, 5)))


def model_facts(scene: str = C.DEFAULT_SCENE) -> list[Fact]:
    """Every documented quantity of ``scene`` as MuJoCo compiled it (SI units, degrees)."""
    m = mujoco.MjModel.from_xml_path(str(model_path(scene)))
    ball_body = m.body(C.BALL_BODY).id
    ball_geom = m.geom(C.BALL_GEOM).id
    tips = tip_geoms(m)
    rigid = rigid_geoms(m)
    fingers = range(1, C.N_FINGERS + 1)
    actuators = [m.actuator(n).id for n in C.ACTOR_NAMES]
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in C.ACTOR_NAMES]
    ir = m.sensor(C.HEIGHT_SENSOR).id
    with MujocoBackend(scene) as backend:
        period = backend.control_period
        heights = {p: backend.reset(p).ball_height for p in C.POSTURES}

    def body(name: str, field: str) -> np.ndarray:
        return getattr(m, field)[m.body(name).id]

    rows: list[Fact] = [
        Fact("timestep", m.opt.timestep, "s", "opt.timestep"),
        Fact(
            "integrator", _enum_name(mujoco.mjtIntegrator(m.opt.integrator)), "", "opt.integrator"
        ),
        Fact("friction cone", _enum_name(mujoco.mjtCone(m.opt.cone)), "", "opt.cone"),
        Fact("impratio", m.opt.impratio, "", "opt.impratio"),
        Fact("default control period", period, "s", "MujocoBackend.control_period"),
        Fact("ball mass", m.body_mass[ball_body], "kg", "body_mass"),
        Fact(
            "ball inertia (principal)",
            _isotropic(m.body_inertia[ball_body]),
            "kg m^2",
            "body_inertia",
        ),
        Fact("ball radius", m.geom_size[ball_geom, 0], "m", "geom_size"),
        Fact(
            "finger base radius (from the axis)",
            _one(np.hypot(*body(f"finger{f}", "body_pos")[:2]) for f in fingers),
            "m",
            "body_pos",
        ),
        Fact(
            "proximal link length",
            _one(body(f"finger{f}_distal", "body_pos")[2] for f in fingers),
            "m",
            "body_pos",
        ),
        Fact("distal link length (to the tip)", _one(m.geom_pos[tips, 2]), "m", "geom_pos"),
        Fact(
            "proximal link mass",
            _one(body(f"finger{f}_proximal", "body_mass") for f in fingers),
            "kg",
            "body_mass",
        ),
        Fact(
            "distal link mass",
            _one(body(f"finger{f}_distal", "body_mass") for f in fingers),
            "kg",
            "body_mass",
        ),
        Fact("tip radius", _one(m.geom_size[tips, 0]), "m", "geom_size"),
    ]
    world = world_geoms(m)
    for label, geoms in (("tip", tips), ("ball", [ball_geom]), ("rigid parts", rigid)):
        rows += [
            Fact(
                f"{label} friction (sliding, torsional, rolling)",
                _one(m.geom_friction[geoms]),
                "-, m, m",
                "geom_friction",
            ),
            Fact(
                f"{label} solref (timeconst, dampratio)",
                _one(m.geom_solref[geoms]),
                "s, -",
                "geom_solref",
            ),
            Fact(f"{label} solimp", _one(m.geom_solimp[geoms, :3]), "-, -, m", "geom_solimp"),
            Fact(f"{label} condim", _one(m.geom_condim[geoms]), "", "geom_condim"),
        ]
    rows += [
        Fact(
            "floor and support friction",
            _one(m.geom_friction[world]),
            "-, m, m",
            "geom_friction",
        ),
        Fact("floor and support solref", _one(m.geom_solref[world]), "s, -", "geom_solref"),
    ]
    rows.append(Fact("tip priority", _one(m.geom_priority[tips]), "", "geom_priority"))
    for kind in C.ACTOR_KINDS:
        ranges = [m.jnt_range[m.joint(C.actor_name(f, kind)).id] for f in fingers]
        rows.append(Fact(f"{kind} joint range", _one(np.degrees(ranges)), "deg", "jnt_range"))
    rows += [
        Fact("actuator kp", _one(m.actuator_gainprm[actuators, 0]), "N m/rad", "gainprm[0]"),
        Fact("actuator timeconst", _one(m.actuator_dynprm[actuators, 0]), "s", "dynprm[0]"),
        Fact("actuator forcerange", _one(m.actuator_forcerange[actuators]), "N m", "forcerange"),
        Fact("joint damping", _one(m.dof_damping[dofs]), "N m s/rad", "dof_damping"),
        Fact("joint armature", _one(m.dof_armature[dofs]), "kg m^2", "dof_armature"),
        Fact("joint frictionloss", _one(m.dof_frictionloss[dofs]), "N m", "dof_frictionloss"),
        Fact("IR cut-off", m.sensor_cutoff[ir], "m", "sensor_cutoff"),
    ]
    rows += [
        Fact(f"IR height, `{p}` keyframe", heights[p], "m", "MujocoBackend.reset().ball_height")
        for p in C.POSTURES
    ]
    return rows


def format_value(value: Value) -> str:
    """A value as the docs print it: four significant digits, tuples joined by ' / '."""
    if isinstance(value, str):
        return value
    if isinstance(value, tuple):
        return " / ".join(format_value(v) for v in value)
    if float(value).is_integer():
        return str(int(value))
    return f"{value:.4g}"


def markdown_table(scenes: Sequence[str] = tuple(C.SCENES)) -> str:
    """The facts of ``scenes`` as one Markdown table; a value that differs names each scene."""
    per_scene = {s: model_facts(s) for s in scenes}
    first = per_scene[scenes[0]]
    lines = ["| quantity | value | unit | MjModel field |", "| --- | --- | --- | --- |"]
    for i, fact in enumerate(first):
        shown = {s: format_value(per_scene[s][i].value) for s in scenes}
        if len(set(shown.values())) == 1:
            value = shown[scenes[0]]
        else:
            value = "; ".join(f"{s.replace('_', ' ')} {v}" for s, v in shown.items())
        lines.append(f"| {fact.quantity} | {value} | {fact.unit} | `{fact.source}` |")
    return "\n".join(lines) + "\n"


# --- sensors ---------------------------------------------------------------------------------
#: Why each value of the ``realistic`` profile is what it is; (unit shown, factor from SI).
SENSOR_SOURCES: dict[str, tuple[str, float, str]] = {
    "encoder_noise": (
        "deg",
        math.degrees(1),
        "magnetic encoder on each actor: noise before quantisation",
    ),
    "encoder_resolution": ("deg", math.degrees(1), "12-bit magnetic encoder: 2 pi / 4096 rad"),
    "ir_noise": ("mm", 1e3, "time-of-flight / triangulation IR sensor at 75-100 mm"),
    "ir_bias": ("mm", 1e3, "per-episode offset of that sensor (mounting, reflectivity)"),
    "imu_rate": ("Hz", 1.0, "Bluetooth LE notifications from the ball"),
    "imu_latency": ("ms", 1e3, "BLE connection interval + the fusion filter's delay"),
    "imu_dropout": ("%", 100.0, "BLE packets lost on the radio link"),
    "imu_noise": ("deg", math.degrees(1), "9-axis fusion chip (BNO055 class) orientation noise"),
    "yaw_drift": (
        "deg/s",
        math.degrees(1),
        "spread of the fusion's yaw drift rate per episode (magnetometer-aided: small)",
    ),
    "yaw_drift_walk": ("deg/s/sqrt(s)", math.degrees(1), "random walk of that drift rate"),
    "gyro_noise": ("rad/s", 1.0, "a conservative MEMS bound; not read by the envs"),
    "accel_noise": ("m/s^2", 1.0, "a conservative MEMS bound; not read by the envs"),
}


def sensor_table(profile: SensorProfile | None = None) -> str:
    """The ``realistic`` sensor profile (or ``profile``) as a Markdown table with sources."""
    profile = SENSOR_PROFILES["realistic"] if profile is None else profile
    lines = ["| field | value | unit | source / reason |", "| --- | --- | --- | --- |"]
    for f in fields(SensorProfile):
        unit, factor, why = SENSOR_SOURCES[f.name]
        value = format_value(getattr(profile, f.name) * factor)
        lines.append(f"| `{f.name}` | {value} | {unit} | {why} |")
    return "\n".join(lines) + "\n"
