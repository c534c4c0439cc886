"""The simulated gripper: :class:`MujocoBackend` runs the MJCF model in ``models/``."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip import constants as C
from dexgrip._paths import model_path
from dexgrip.backends.base import Backend, GripperState, GroundTruth
from dexgrip.backends.randomization import PhysicsSample
from dexgrip.backends.sensors import SensorModel, SensorProfile, sensor_profile
from dexgrip.rotations import quat_to_euler, unit_quat


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of Gaussian sensor noise (all zero = noise off).

    Attributes:
        encoder: actor position noise, radians.
        height: infrared distance noise, metres.
        imu_angle: IMU orientation noise, radians (a random small rotation per reading).
        gyro: IMU angular velocity noise, rad/s.
        accel: IMU accelerometer noise, m/s^2.
    """

    encoder: float = 0.0
    height: float = 0.0
    imu_angle: float = 0.0
    gyro: float = 0.0
    accel: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorNoise.{name}={value!r} must be a finite value >= 0")

    def profile(self) -> SensorProfile:
        """The same white noise as a :class:`SensorProfile` (no latency, bias or drift)."""
        return SensorProfile(
            encoder_noise=self.encoder,
            ir_noise=self.height,
            imu_noise=self.imu_angle,
            gyro_noise=self.gyro,
            accel_noise=self.accel,
        )


#: White noise only (encoder ~0.3 deg, IR ~1 mm, IMU ~1 deg); see also the ``realistic``
#: :data:`~dexgrip.backends.sensors.SENSOR_PROFILES` entry, which adds latency, bias and drift.
REALISTIC_NOISE = SensorNoise(encoder=0.005, height=0.001, imu_angle=0.017, gyro=0.01, accel=0.05)


class MujocoBackend(Backend):
    """The FESTO gripper simulated in MuJoCo.

    Args:
        scene: one of :data:`dexgrip.constants.SCENES` (``"upright"`` or ``"top_mounted"``).
        control_period: seconds of simulated time per :meth:`advance` (default 0.2 s: three
            actuator time constants, so a commanded level is reached before the next command).
        substeps: physics steps per control period; default ``control_period / timestep``.
            Giving both sets the timestep to ``control_period / substeps``.
        noise: white sensor noise (default: off); a shorthand for a ``sensors`` profile.
        sensors: a sensor profile: ``"ideal"`` (default), ``"realistic"``, a
            :class:`~dexgrip.backends.sensors.SensorProfile` or a dict of its fields.
        seed: seed of the sensor and disturbance generator.
        model_file: an MJCF file to load instead of a shipped scene (same names required).

    The simulator's ``model`` and ``data`` are public for tests and diagnostics only; envs use
    :meth:`read` and never look inside.
    """

    supports_rendering = True
    supports_ground_truth = True
    supports_randomization = True

    def __init__(
        self,
        scene: str = C.DEFAULT_SCENE,
        *,
        control_period: float = C.CONTROL_PERIOD_S,
        substeps: int | None = None,
        noise: SensorNoise | None = None,
        sensors: str | SensorProfile | dict | None = None,
        seed: int | None = None,
        model_file: str | None = None,
    ) -> None:
        path = model_path(scene) if model_file is None else _existing(model_file)
        self.scene = scene
        self.model = mujoco.MjModel.from_xml_path(str(path))
        self.data = mujoco.MjData(self.model)
        if not (math.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period={control_period!r} must be a positive number of s")
        if substeps is None:
            substeps = round(control_period / self.model.opt.timestep)
            if substeps < 1 or not math.isclose(
                substeps * self.model.opt.timestep, control_period, rel_tol=1e-6
            ):
                raise ValueError(
                    f"control_period={control_period} s is not a multiple of the model's "
                    f"timestep {self.model.opt.timestep} s; pass substeps= as well"
                )
        elif substeps < 1:
            raise ValueError(f"substeps={substeps!r} must be >= 1")
        else:
            self.model.opt.timestep = control_period / substeps
        self.substeps = int(substeps)
        self.control_period = float(control_period)
        if noise is not None and sensors is not None:
            raise ValueError("pass noise= or sensors=, not both (noise is a white-noise profile)")
        self.sensor_profile = noise.profile() if noise is not None else sensor_profile(sensors)
        self._rng_seed: int | None = seed
        self._rng_drawn: np.random.Generator | None = None
        self._sensors = SensorModel(self.sensor_profile, self._rng)
        self._lookup()
        self._nominal = self._nominal_physics()
        self.physics = PhysicsSample()
        self._push_steps = 0  # physics steps left of the current push
        self._push = np.zeros(3)
        self._renderer: mujoco.Renderer | None = None
        self._step = 0
        self._targets = np.zeros(C.N_ACTORS)
        self._closed = False
        self.reset("rest")

    # --- setup ----------------------------------------------------------------------------
    def _lookup(self) -> None:
        """Resolve every name once; the hot path uses integer indices only."""
        m = self.model

        def sensor_slice(name: str) -> slice:
            sid = _id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr, dim = m.sensor_adr[sid], m.sensor_dim[sid]
            return slice(int(adr), int(adr + dim))

        self._actuator_ids = np.array(
            [_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in C.ACTOR_NAMES]
        )
        self._encoder = np.array(
            [sensor_slice(C.ACTOR_POS_SENSOR_PREFIX + n).start for n in C.ACTOR_NAMES]
        )
        self._height = sensor_slice(C.HEIGHT_SENSOR)
        self._imu_quat = sensor_slice(C.IMU_QUAT_SENSOR)
        self._imu_gyro = sensor_slice(C.IMU_GYRO_SENSOR)
        self._imu_accel = sensor_slice(C.IMU_ACCEL_SENSOR)
        self._height_cutoff = float(
            m.sensor_cutoff[_id(m, mujoco.mjtObj.mjOBJ_SENSOR, C.HEIGHT_SENSOR)]
        )
        ball_joint = _id(m, mujoco.mjtObj.mjOBJ_JOINT, C.BALL_JOINT)
        self._ball_qadr = int(m.jnt_qposadr[ball_joint])
        self._ball_vadr = int(m.jnt_dofadr[ball_joint])
        self._ball_body = _id(m, mujoco.mjtObj.mjOBJ_BODY, C.BALL_BODY)
        self._ball_geom = _id(m, mujoco.mjtObj.mjOBJ_GEOM, C.BALL_GEOM)
        self._tip_geoms = {
            _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"finger{f}{C.FINGER_TIP_GEOM_SUFFIX}")
            for f in range(1, C.N_FINGERS + 1)
        }
        finger_bodies = {b for b in range(m.nbody) if (m.body(b).name or "").startswith("finger")}
        self._finger_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in finger_bodies}
        self._keys = {}
        for posture in C.POSTURES:
            kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, posture)
            if kid < 0:
                raise ValueError(f"model has no keyframe {posture!r}; regenerate keyframes")
            self._keys[posture] = kid
        self._keys_without_act = {
            posture for posture, kid in self._keys.items() if not np.isfinite(m.key_act[kid]).all()
        }
        ctrl_range = m.actuator_ctrlrange[self._actuator_ids]
        self.actor_low = ctrl_range[:, 0].copy()
        self.actor_high = ctrl_range[:, 1].copy()

    # --- Backend interface ----------------------------------------------------------------
    def reset(
        self,
        posture: str = "rest",
        *,
        ball_quat: ArrayLike | None = None,
        seed: int | None = None,
    ) -> GripperState:
        """Load the posture's keyframe (qpos, qvel, actuator activations, ctrl, mocap).

        ``ball_quat`` (w, x, y, z) turns the ball in place; the ball is a sphere, so the
        contacts do not change, only where the logo points.
        """
        self.check_posture(posture)
        quat = None if ball_quat is None else _ball_quat(ball_quat)
        if seed is not None:  # the generator is made when first used (most resets need none)
            self._rng_seed, self._rng_drawn = seed, None
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._keys[posture])
        if quat is not None:
            self.data.qpos[self._ball_qadr + 3 : self._ball_qadr + 7] = quat
        if posture == "rest":  # a drawn ball radius: the ball rests on its support, not in it
            self.data.qpos[self._ball_qadr + 2] += self._radius_change()
        if posture in self._keys_without_act:
            self.data.act[:] = self.data.ctrl[self.model.actuator_actadr >= 0]
        mujoco.mj_forward(self.model, self.data)
        self._targets = self.data.ctrl[self._actuator_ids].copy()
        self._step = 0
        self.data.xfrc_applied[self._ball_body] = 0.0
        self._push_steps = 0
        self._sample_steps = self._imu_steps()  # the profile is fixed until the next reset
        self._to_sample = self._sample_steps if self._sensors.sample_interval else 0
        if not self._sensors.profile.ideal:  # an ideal profile's reads skip the sensor model
            sd = self.data.sensordata
            self._sensors.begin(
                self._rng,
                float(self.data.time),
                sd[self._imu_quat],
                sd[self._imu_gyro],
                sd[self._imu_accel],
            )
        return self.read()

    @property
    def _rng(self) -> np.random.Generator:
        """The backend's generator (sensor errors, pushes), seeded at the last seeded reset."""
        if self._rng_drawn is None:
            self._rng_drawn = np.random.default_rng(self._rng_seed)
        return self._rng_drawn

    def command(self, targets: ArrayLike) -> NDArray[np.float64]:
        clipped = self.validate_targets(targets)
        self.data.ctrl[self._actuator_ids] = clipped
        self._targets = clipped
        return clipped.copy()

    def advance(self) -> GripperState:
        if self._sensors.sample_interval == 0 and self.physics.push_rate == 0:
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        else:
            self._advance_in_pieces()
        self._step += 1
        return self.read()

    def _imu_steps(self) -> int:
        """Physics steps between two IMU samples."""
        return max(1, round(self._sensors.sample_interval / self.model.opt.timestep))

    def _advance_in_pieces(self) -> None:
        """One control period in pieces: the IMU samples on its own clock (which runs on
        across periods) and a push starts at a random step."""
        push_at = self._draw_push_start()
        sampling = self._sensors.sample_interval > 0
        sd = self.data.sensordata
        step = 0
        while step < self.substeps:
            n = self.substeps - step
            if sampling:
                n = min(n, self._to_sample)
            if push_at is not None and step < push_at:
                n = min(n, push_at - step)
            elif push_at == step:
                self._start_push()
            if self._push_steps > 0:
                n = min(n, self._push_steps)
                self.data.xfrc_applied[self._ball_body, :3] = self._push
                self._push_steps -= n
            mujoco.mj_step(self.model, self.data, nstep=n)
            self.data.xfrc_applied[self._ball_body, :3] = 0.0
            step += n
            if sampling:
                self._to_sample -= n
                if self._to_sample == 0:
                    self._to_sample = self._sample_steps
                    self._sensors.record_imu(
                        float(self.data.time),
                        sd[self._imu_quat],
                        sd[self._imu_gyro],
                        sd[self._imu_accel],
                    )

    def _start_push(self) -> None:
        """A push of ``push_force`` N in a uniformly random direction for ``push_duration`` s."""
        duration = self.physics.push_duration / self.model.opt.timestep
        self._push_steps = max(1, round(duration))
        direction = self._rng.normal(size=3)
        self._push = self.physics.push_force * direction / np.linalg.norm(direction)

    def _draw_push_start(self) -> int | None:
        """Physics step of this period at which a push starts (None: no push)."""
        rate = self.physics.push_rate
        if rate == 0 or self._rng.random() >= 1.0 - math.exp(-rate * self.control_period):
            return None
        return int(self._rng.integers(self.substeps))

    def read(self) -> GripperState:
        sd = self.data.sensordata
        t = self.data.time
        height = float(sd[self._height.start])
        if height < 0:  # nothing in front of the sensor within its range
            height = self._height_cutoff
        if self._sensors.profile.ideal:
            positions = sd[self._encoder]  # an index array: a copy
            quat = sd[self._imu_quat]
            gyro = sd[self._imu_gyro].copy()
            accel = sd[self._imu_accel].copy()
            imu_time = t
        else:
            positions = self._sensors.encoder_reading(sd[self._encoder].copy())
            height = self._sensors.height_reading(height, self._height_cutoff)
            if not self._sensors.sample_interval:  # no radio model: sample at every read
                self._sensors.record_imu(
                    t, sd[self._imu_quat], sd[self._imu_gyro], sd[self._imu_accel]
                )
            sample = self._sensors.imu_reading(t)
            quat, gyro, accel, imu_time = (
                sample.quat,
                sample.gyro.copy(),
                sample.accel.copy(),
                sample.time,
            )
        w, x, y, z = quat.tolist()  # floats: quicker than numpy on 4 numbers
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if norm == 0:
            raise ValueError(f"the IMU reads the zero quaternion {quat.tolist()}; check its sensor")
        # a NaN reading stays NaN here and is refused by quat_to_euler, which normalises again
        unit = (w / norm, x / norm, y / norm, z / norm)
        return GripperState(
            actor_positions=positions,
            actor_targets=self._targets.copy(),
            ball_height=height,
            ball_quat=np.array(unit),
            ball_euler=quat_to_euler(unit),
            gyro=gyro,
            accel=accel,
            time=t,
            imu_time=imu_time,
            step=self._step,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._closed = True

    # --- domain randomisation ---------------------------------------------------------------
    def randomize(self, sample: PhysicsSample | None) -> None:
        """Give the model one drawn gripper (None: the nominal one) until the next call.

        Takes effect at the next :meth:`reset`, which every env calls right after this.
        """
        sample = PhysicsSample() if sample is None else sample
        m, nom = self.model, self._nominal
        tips = self._tip_list
        m.geom_friction[tips, 0] = nom["tip_friction"][:, 0] * sample.tip_friction
        m.geom_friction[tips, 1] = nom["tip_friction"][:, 1] * sample.tip_torsion
        mass = nom["ball_mass"] if sample.ball_mass is None else sample.ball_mass
        m.body_mass[self._ball_body] = mass
        m.body_inertia[self._ball_body] = nom["ball_inertia"] * (mass / nom["ball_mass"])
        m.body_ipos[self._ball_body] = nom["ball_ipos"] + np.asarray(sample.ball_com_offset)
        radius = nom["ball_radius"] if sample.ball_radius is None else sample.ball_radius
        m.geom_size[self._ball_geom, 0] = radius
        m.geom_rbound[self._ball_geom] = radius
        m.geom_aabb[self._ball_geom, 3:] = radius
        acts = self._actuator_ids
        kp = nom["kp"] * np.asarray(sample.actuator_stiffness)
        m.actuator_gainprm[acts, 0] = kp
        m.actuator_biasprm[acts, 1] = -kp
        m.actuator_forcerange[acts] = nom["forcerange"] * np.asarray(sample.actuator_force)[:, None]
        m.actuator_dynprm[acts, 0] = nom["timeconst"] * np.asarray(sample.actuator_lag)
        m.dof_damping[self._actor_dofs] = nom["damping"] * np.asarray(sample.joint_damping)
        period = nom["control_period"] if sample.control_period is None else sample.control_period
        self.substeps = max(1, round(period / m.opt.timestep))
        self.control_period = self.substeps * float(m.opt.timestep)
        profile = self.sensor_profile.scaled(sample.sensor_scale)
        if sample.imu_latency is not None and profile.imu_rate > 0:
            profile = replace(profile, imu_latency=sample.imu_latency)
        self._sensors.profile = profile
        mujoco.mj_setConst(m, self.data)
        self.physics = sample

    def _nominal_physics(self) -> dict:
        """The loaded model's values of everything :meth:`randomize` changes."""
        m = self.model
        self._tip_list = np.array(sorted(self._tip_geoms))
        self._actor_dofs = np.array(
            [m.jnt_dofadr[_id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in C.ACTOR_NAMES]
        )
        acts = self._actuator_ids
        # a drawn centre of mass moves the ball's inertial frame off its body frame
        m.body_simple[self._ball_body] = 0
        m.body_sameframe[self._ball_body] = 0
        return {
            "tip_friction": m.geom_friction[self._tip_list, :2].copy(),
            "ball_mass": float(m.body_mass[self._ball_body]),
            "ball_inertia": m.body_inertia[self._ball_body].copy(),
            "ball_ipos": m.body_ipos[self._ball_body].copy(),
            "ball_radius": float(m.geom_size[self._ball_geom, 0]),
            "kp": m.actuator_gainprm[acts, 0].copy(),
            "forcerange": m.actuator_forcerange[acts].copy(),
            "timeconst": m.actuator_dynprm[acts, 0].copy(),
            "damping": m.dof_damping[self._actor_dofs].copy(),
            "control_period": self.control_period,
        }

    def _radius_change(self) -> float:
        """Drawn minus nominal ball radius, m."""
        return float(self.model.geom_size[self._ball_geom, 0]) - self._nominal["ball_radius"]

    # --- optional capabilities ------------------------------------------------------------
    def posture_targets(self, posture: str) -> NDArray[np.float64]:
        """The keyframe's actuator targets (radians) in ACTOR_NAMES order."""
        self.check_posture(posture)
        return self.model.key_ctrl[self._keys[posture]][self._actuator_ids].copy()

    def render(self, width: int = 640, height: int = 480, camera: str | None = None) -> np.ndarray:
        """RGB frame from a named camera of the scene (default: the free camera)."""
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (
            width,
            height,
        ):
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        if (
            camera is not None
            and mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0
        ):
            cams = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise ValueError(f"unknown camera {camera!r}; the scene has {cams}")
        self._renderer.update_scene(self.data, camera=camera if camera is not None else -1)
        return self._renderer.render()

    def ground_truth(self) -> GroundTruth:
        floor = False
        tips = fingers = 0
        d = self.data
        for i in range(d.ncon):
            g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            if self._ball_geom not in (g1, g2):
                continue
            other = g2 if g1 == self._ball_geom else g1
            if other in self._tip_geoms:
                tips += 1
            if other in self._finger_geoms:
                fingers += 1
            else:
                floor = True
        return GroundTruth(
            ball_position=d.xpos[self._ball_body].copy(),
            ball_quat=d.xquat[self._ball_body].copy(),
            touching_floor=floor,
            tip_contacts=tips,
            finger_contacts=fingers,
        )

    def warnings(self) -> dict[str, int]:
        """MuJoCo warning counters that are non-zero (empty when the physics is healthy)."""
        out = {}
        for i, stat in enumerate(self.data.warning):
            if stat.number:
                out[mujoco.mjtWarning(i).name] = int(stat.number)
        return out

    # --- internals ------------------------------------------------------------------------


def _ball_quat(quat: ArrayLike) -> tuple[float, float, float, float]:
    """``quat`` (w, x, y, z) scaled to unit length; a ``ball_quat`` error where it cannot be."""
    try:
        return unit_quat(quat, min_norm=1e-9)
    except ValueError:
        raise ValueError(
            f"ball_quat must be a finite non-zero (w, x, y, z), got {quat!r}"
        ) from None


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"model has no {kind.name[6:].lower()} named {name!r}")
    return int(i)


def _existing(path: str) -> str:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file {p} does not exist; pass an MJCF path or a scene name")
    return str(p)
