"""``dexgrip/Skill-v0``: one low-level skill of the paper (section IV.A) on any backend."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dexgrip.backends.base import Backend, GripperState
from dexgrip.backends.randomization import (
    PhysicsRanges,
    draw_physics,
    physics_ranges,
    require_randomizable,
)
from dexgrip.backends.sensors import SensorProfile
from dexgrip.constants import (
    DEFAULT_SCENE,
    IR_READINGS,
    MM_PER_M,
    N_ACTORS,
    SEED_BOUND,
    VIDEO_SIZE,
)
from dexgrip.envs.actions import LATERAL_MODES, N_ACTIONS, ActionMapping, LateralMode
from dexgrip.envs.levels import N_LEVELS, LevelGrid
from dexgrip.envs.observations import SKILL_ENV_OBS_MODES
from dexgrip.envs.skills import skill_spec
from dexgrip.rotations import random_quat, rotation_vector_between

#: Old constructor keywords and their names today (a height and a reward, not RL's gamma and
#: epsilon).
RENAMED_KWARGS = {"gamma": "lift_height", "epsilon": "step_reward"}
#: A warm-up that loses the ball is redrawn this many times, then the episode starts without.
WARMUP_RETRIES = 10


class SkillEnv(gym.Env[np.ndarray, np.int64]):
    """
    ## Description

    One low-level skill of *Dexterous Manipulation Using Hierarchical Reinforcement Learning*
    (lift the ball, roll it about x or y, twist it about z, or set it down) on the FESTO
    four-finger gripper. The env talks only to a :class:`~dexgrip.backends.Backend` and computes
    everything from the :class:`~dexgrip.backends.GripperState` the real gripper also measures,
    so it runs unchanged on the simulation and on the CAN hardware backend.

    ## Action Space

    ``Discrete(49)``: the finger-pair action ``(i, j)`` with index ``7 * (i - 1) + (j - 1)``;
    ``i`` moves pair 1 (fingers 1 & 3), ``j`` pair 2 (fingers 2 & 4):

    | move | name | actor (XML joint suffix) | effect | unit |
    | --- | --- | --- | --- | --- |
    | 1 | left | actor 1 (`_lateral`) | +1 level | 7 deg |
    | 2 | right | actor 1 (`_lateral`) | -1 level | 7 deg |
    | 3 | forward | actor 2 (`_swing`) | +1 level | 8 deg |
    | 4 | backward | actor 2 (`_swing`) | -1 level | 8 deg |
    | 5 | bend | actor 3 (`_bend`) | +1 level | 14 deg |
    | 6 | stretch | actor 3 (`_bend`) | -1 level | 14 deg |
    | 7 | pause | - | none | |

    Each action changes the commanded level of the moved actors by one, then waits one
    control period (0.2 s). A move past the end of a range saturates: that actor stays at its
    end level. Left/right of each pair is mirrored as ``twist`` or ``shift``
    (:mod:`dexgrip.envs.actions`); the skill chooses the default (:mod:`dexgrip.envs.skills`).

    ## Observation Space

    ``obs_mode="discrete"`` (default): ``MultiDiscrete([5] * 12)``, the level nearest to each
    measured actor position, in ``dexgrip.constants.ACTOR_NAMES`` order (finger 1 lateral,
    swing, bend, finger 2 ..., the paper's 5^12 states).
    ``obs_mode="continuous"``: ``Box(-1, 1, (12,), float32)``, the measured positions scaled
    linearly over each actor's range.

    ## Rewards

    Reward (1) of the paper, as named terms (all in ``info["reward_terms"]``; their sum is the
    reward): ``below_gamma`` = -1 while the IR height < ``lift_height`` (the paper's gamma);
    once height >= ``lift_height``, ``lifted`` = ``step_reward`` (the paper's epsilon) and
    ``progress`` = delta, the progress in the skill's direction this
    step: degrees turned about the skill's world axis (rotations, from the IMU), millimetres
    gained (lift), millimetres descended without falling (lower; see below).

    ``lower`` is the reverse task, so its terms differ: ``progress`` = mm descended this step
    (any height), ``lifted`` = ``step_reward`` per step while descending at most ``max_descent``,
    and ``fall`` = -1 for a step that fell further than ``max_descent``.

    ## Starting State

    ``lift`` starts from the ``rest`` posture (ball on the seat, fingers open), all others from
    ``grasp`` (ball held). The ball's orientation is uniformly random from the env's seed.

    ## Episode End

    Terminates when the ball drops: height falls below ``lift_height - drop_margin`` after it was
    held (held from the start for all skills but ``lift``; the margin keeps IR noise from
    turning a held ball into a drop), or the IR sensor stops seeing it in the hand (height
    above ``max_height``, e.g. the ball fell off sideways). With ``randomize``, each reset
    draws a new gripper from the env's ``np_random``; its values are in ``info["physics"]``.
    ``lower`` terminates when the ball is down on its seat (height <= ``bottom_height``), a
    success unless it fell.
    Truncates after ``max_episode_steps`` (registration default 100).

    ## Arguments

    | argument | default | meaning |
    | --- | --- | --- |
    | ``skill`` | required | one of ``dexgrip.SKILLS`` |
    | ``backend`` | new ``MujocoBackend()`` | any :class:`~dexgrip.backends.Backend` |
    | ``obs_mode`` | ``"discrete"`` | ``"discrete"`` or ``"continuous"`` |
    | ``lift_height`` | scene's: 0.083 m | IR height above which the ball is lifted (seat: 0.075) |
    | ``step_reward`` | 0.1 | reward per step while lifted |
    | ``bottom_height`` | scene's: 0.078 m | IR height at or below which the ball is on the seat |
    | ``max_descent`` | 0.010 m | fastest descent per step that ``lower`` counts as controlled |
    | ``max_height`` | scene's: 0.13 m | above this the IR no longer sees the ball in the hand |
    | ``drop_margin`` | 0.003 m | a held ball is dropped below ``lift_height - drop_margin`` |
    | ``scene`` | backend's | whose IR readings apply, and the scene of the env's own backend |
    | ``sensors`` | ``"ideal"`` | sensor profile of the env's own ``MujocoBackend`` |
    | ``randomize`` | None | ``True``, a dict or ``PhysicsRanges``: a new gripper per reset |
    | ``lateral_modes`` | skill default | ``(pair1, pair2)``, each ``"twist"`` or ``"shift"`` |
    | ``render_mode`` | None | ``"rgb_array"`` or ``"human"`` |

    "Height", "above" and "below" here are the IR reading in the scene's lifting direction
    (:data:`dexgrip.constants.IR_READINGS`, whose values are the thresholds' defaults; the
    upright scene's are in the table above). In ``top_mounted`` the sensor looks down at a
    ball hanging in the grasp: lifting lowers the reading and a drop raises it past
    ``lift_height``.
    There a ball on the support of ``rest`` already reads as in the hand (the sensor cannot
    tell it from a gripped one), so ``lift`` has no meaningful reward on that scene.

    ## Version History

    * v0: initial version; the drop margin, sensor profiles and randomisation keep its
      semantics under ideal sensors (a held ball between ``lift_height - drop_margin`` and
      ``lift_height`` is no longer a drop). On ``top_mounted`` the thresholds follow that scene's
      IR readings (it used the upright scene's and reported a drop on the first step).
      The keywords ``gamma`` and ``epsilon`` are now ``lift_height`` and ``step_reward``
      (same meaning; the old names raise a ``TypeError`` naming the new one).
    """

    # not a ClassVar: gymnasium.Env declares metadata an instance variable
    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 5}  # noqa: RUF012

    def __init__(
        self,
        skill: str,
        *,
        backend: Backend | None = None,
        obs_mode: str = "discrete",
        lift_height: float | None = None,
        step_reward: float = 0.1,
        bottom_height: float | None = None,
        max_descent: float = 0.010,
        max_height: float | None = None,
        drop_margin: float = 0.003,
        scene: str | None = None,
        lateral_modes: tuple[str, str] | None = None,
        sensors: str | SensorProfile | dict[str, Any] | None = None,
        randomize: bool | str | dict[str, Any] | PhysicsRanges | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = VIDEO_SIZE,
        **renamed: Any,
    ) -> None:
        _refuse_renamed(renamed)
        self.spec_ = skill_spec(skill)
        self.skill = skill
        self._check_modes(obs_mode, render_mode)
        self.mapping = self._mapping(lateral_modes)
        self._deltas = self.mapping.deltas.astype(np.int64)
        self.obs_mode = obs_mode
        self._owns_backend = backend is None
        self.backend = backend = own_backend(backend, sensors, scene)
        try:
            self.scene = _scene_of(backend, scene)
            ir = IR_READINGS[self.scene]
            self.lift_sign = ir.lift_sign
            self.lift_height = ir.lift_height if lift_height is None else lift_height
            self.step_reward = step_reward
            self.bottom_height = ir.bottom_height if bottom_height is None else bottom_height
            self.max_descent = max_descent
            self.max_height = ir.max_height if max_height is None else max_height
            self.drop_margin = drop_margin
            self._check_thresholds()
        except ValueError:
            if self._owns_backend:
                backend.close()
            raise
        self.randomize = physics_ranges(randomize)
        self.render_mode = render_mode
        self.render_size = render_size
        require_randomizable(backend, self.randomize)
        self.grid = LevelGrid(np.asarray(backend.actor_low), np.asarray(backend.actor_high))
        self._axis = self.spec_.axis
        self.action_space = spaces.Discrete(N_ACTIONS)
        if obs_mode == "discrete":
            self.observation_space = spaces.MultiDiscrete([N_LEVELS] * N_ACTORS)
        else:
            self.observation_space = spaces.Box(-1.0, 1.0, (N_ACTORS,), dtype=np.float32)
        self._levels = np.zeros(N_ACTORS, dtype=np.int64)
        self._state: GripperState | None = None
        self._held = False
        self._viewer: Any = None

    def _check_modes(self, obs_mode: str, render_mode: str | None) -> None:
        if obs_mode not in SKILL_ENV_OBS_MODES:
            modes = SKILL_ENV_OBS_MODES
            raise ValueError(f"unknown obs_mode {obs_mode!r}; choose one of {modes}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = self.metadata["render_modes"]
            raise ValueError(f"unknown render_mode {render_mode!r}; choose one of {modes}")

    def _mapping(self, lateral_modes: tuple[str, str] | None) -> ActionMapping:
        """The skill's action mapping, or the one ``lateral_modes`` ask for."""
        if lateral_modes is None:
            return self.spec_.mapping
        if len(lateral_modes) != 2:
            raise ValueError(f"lateral_modes must be (pair1, pair2) from {LATERAL_MODES}")
        pair1, pair2 = cast(tuple[LateralMode, LateralMode], tuple(lateral_modes))
        return ActionMapping(pair1, pair2)

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset to the skill's start posture with a random ball orientation.

        ``options`` (all optional): ``"posture"`` (``"rest"`` or ``"grasp"``) and
        ``"ball_quat"`` (w, x, y, z) override the start; ``"warmup_steps"`` = n first plays n
        uniformly random actions from the env's seed (not part of the episode), so that
        learners see more varied finger configurations; a warm-up that loses the ball is
        redrawn (up to 10 times, then the episode starts without warm-up).
        """
        super().reset(seed=seed)
        options = options or {}
        posture = options.get("posture", self.spec_.start)
        warmup = int(options.get("warmup_steps", 0))
        if warmup < 0:
            raise ValueError(f"warmup_steps={warmup} must be >= 0")
        quat = options.get("ball_quat")
        if quat is None:
            quat = random_quat(self.np_random)
        physics = self._draw_physics()
        for attempt in range(WARMUP_RETRIES + 1):
            backend_seed = int(self.np_random.integers(SEED_BOUND))
            state = self.backend.reset(posture, ball_quat=quat, seed=backend_seed)
            self._begin(state)
            n = warmup if attempt < WARMUP_RETRIES else 0
            for _ in range(n):
                self._apply(int(self.np_random.integers(N_ACTIONS)))
                state = self.backend.advance()
                if self._held and self._lost_grip(state.ball_height):
                    break
            else:
                break
        if warmup:
            self._begin(state)
        info = self._info(state, 0.0, {}, dropped=False)
        if physics is not None:
            info["physics"] = physics
        return self._observe(state), info

    def _draw_physics(self) -> dict[str, Any] | None:
        """Draw this episode's gripper from ``randomize`` and give it to the backend."""
        if self.randomize is None:
            return None
        return draw_physics(self.backend, self.randomize, self.np_random)

    def _check_thresholds(self) -> None:
        """Finite thresholds, ordered in the scene's lifting direction."""
        names = (
            "lift_height",
            "step_reward",
            "bottom_height",
            "max_descent",
            "max_height",
            "drop_margin",
        )
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value)
            ):
                raise ValueError(f"{name}={value!r} must be a finite number")
            setattr(self, name, float(value))
        if self.lift_height <= 0 or self.bottom_height <= 0 or self.max_height < 0:
            raise ValueError(
                f"IR readings must be >= 0 m with lift_height, bottom_height > 0; got "
                f"lift_height={self.lift_height}, bottom_height={self.bottom_height}, "
                f"max_height={self.max_height}"
            )
        if self.max_descent <= 0 or self.step_reward < 0:
            raise ValueError(
                f"need max_descent > 0 and step_reward >= 0; got max_descent="
                f"{self.max_descent}, step_reward={self.step_reward}"
            )
        way = "above" if self.lift_sign > 0 else "below"
        span = self.lift_sign * (self.lift_height - self.bottom_height)
        if not (span > 0 and self.lift_sign * (self.max_height - self.lift_height) > 0):
            raise ValueError(
                f"on the {self.scene} scene lift_height must lie {way} bottom_height and "
                f"max_height {way} lift_height; got bottom_height={self.bottom_height}, "
                f"lift_height={self.lift_height}, max_height={self.max_height}"
            )
        if not 0 <= self.drop_margin < span:
            raise ValueError(
                f"drop_margin={self.drop_margin} must be in [0, |lift_height - bottom_height| "
                f"= {span:.4f}) m"
            )

    def continue_episode(self) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode from wherever the backend is now, without resetting it.

        The hierarchy runs skills back to back on one gripper this way: the commanded levels
        are taken from the backend's current targets, and the ball counts as held if it is
        past ``lift_height``.
        """
        state = self.backend.read()
        self._begin(state)
        return self._observe(state), self._info(state, 0.0, {}, dropped=False)

    def _begin(self, state: GripperState) -> None:
        self._levels = self.grid.nearest(state.actor_targets)
        self._state = state
        self._held = self.spec_.kind != "lift" or self.ball_in_hand(state.ball_height)

    def _lift(self, height: float, reference: float) -> float:
        """How far (m) ``height`` lies past ``reference`` in the lifting direction."""
        return self.lift_sign * (height - reference)

    def ball_in_hand(self, height: float) -> bool:
        """Whether the IR height ``height`` (m, e.g. ``info["height"]``) says the ball is
        lifted (past ``lift_height``) and still seen in the hand (not past ``max_height``)."""
        return (
            self._lift(height, self.lift_height) >= 0 and self._lift(self.max_height, height) >= 0
        )

    @property
    def ball_held(self) -> bool:
        """Whether the episode holds the ball now: a later fall below the margin is a drop
        (true from the start for all skills but ``lift``, which must lift it first)."""
        return self._held

    def _lost_grip(self, height: float) -> bool:
        """The IR height says a held ball has left the hand (back past the margin, or unseen)."""
        return (
            self._lift(self.lift_height, height) > self.drop_margin
            or self._lift(height, self.max_height) > 0
        )

    def _on_bottom(self, height: float) -> bool:
        """The IR height says the ball is down on its seat or support."""
        return self._lift(self.bottom_height, height) >= 0

    def _apply(self, action: int) -> None:
        """Move the commanded levels by ``action`` and send them (no waiting)."""
        levels = self._levels + self._deltas[action]
        self._levels = np.minimum(np.maximum(levels, 0), N_LEVELS - 1)
        self.backend.command(self.grid.targets(self._levels))

    def step(
        self, action: np.int64 | int
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not (isinstance(action, (int, np.integer)) and 0 <= action < N_ACTIONS) and not (
            self.action_space.contains(action)
        ):
            raise ValueError(
                f"action {action!r} is not in Discrete({N_ACTIONS}); pass an integer 0..48 "
                "(see dexgrip.envs.actions.pair_to_action)"
            )
        prev = self._state
        self._levels = np.minimum(
            np.maximum(self._levels + self._deltas[int(action)], 0), N_LEVELS - 1
        )
        self.backend.command(self.grid.targets(self._levels))
        state = self.backend.advance()
        self._state = state
        terms, angle, dropped, done = self._reward(prev, state)
        reward = float(sum(terms.values()))
        info = self._info(state, angle, terms, dropped=dropped)
        if self.render_mode == "human":
            self.render()
        return self._observe(state), reward, done, False, info

    @property
    def reading(self) -> GripperState | None:
        """The backend reading behind the latest observation (None before the first reset)."""
        return self._state

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "rgb_array":
            w, h = self.render_size
            return self.backend.render(w, h)
        self._render_human()
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._owns_backend:
            self.backend.close()

    # --- internals ------------------------------------------------------------------------
    def _observe(self, state: GripperState) -> np.ndarray:
        if self.obs_mode == "discrete":
            return self.grid.nearest(state.actor_positions)
        return self.grid.normalise(state.actor_positions)

    def _reward(
        self, prev: GripperState, state: GripperState
    ) -> tuple[dict[str, float], float, bool, bool]:
        """Reward terms, angle turned about the skill axis (deg), dropped, terminated."""
        height = state.ball_height
        lifted = self.ball_in_hand(height)
        angle = 0.0
        if self._axis is not None:
            try:
                x, y, z = rotation_vector_between(prev.ball_quat, state.ball_quat).tolist()
            except ValueError:
                if _finite(prev.ball_quat) and _finite(state.ball_quat):
                    raise  # a zero or malformed quaternion: the backend's fault, not a glitch
            else:  # an IMU glitch (NaN or inf) turns the ball by 0
                ax, ay, az = self._axis
                angle = math.degrees(x * ax + y * ay + z * az)
        kind = self.spec_.kind
        if kind == "lower":
            descent = self._lift(prev.ball_height, height)
            fell = descent > self.max_descent or not (self._lift(self.max_height, height) >= 0)
            terms = {
                "fall": -1.0 if fell else 0.0,
                "lifted": 0.0 if fell else self.step_reward,
                "progress": MM_PER_M * max(descent, 0.0),
            }
            done = fell or self._on_bottom(height)
            return terms, angle, fell, done
        dropped = self._held and self._lost_grip(height)
        if lifted:
            self._held = True
            if kind == "rotate":
                progress = angle
            else:
                progress = MM_PER_M * self._lift(height, prev.ball_height)
            terms = {"below_gamma": 0.0, "lifted": self.step_reward, "progress": progress}
        else:
            terms = {"below_gamma": -1.0, "lifted": 0.0, "progress": 0.0}
        return terms, angle, dropped, dropped

    def _info(
        self, state: GripperState, angle: float, terms: dict[str, float], *, dropped: bool
    ) -> dict[str, Any]:
        return {
            "height": state.ball_height,
            "lift": self._lift(state.ball_height, self.lift_height),
            "ball_quat": state.ball_quat,
            "ball_euler": state.ball_euler,
            "gyro": state.gyro,
            "angle_change": angle,
            "dropped": dropped,
            "touching_bottom": self._on_bottom(state.ball_height),
            "reward_terms": terms,
            "levels": self._levels.copy(),
            "time": state.time,
        }

    def _render_human(self) -> None:
        try:  # here, not at the top: the env runs on backends and machines without MuJoCo
            import mujoco.viewer
        except ImportError as exc:  # pragma: no cover
            raise RuntimeError("render_mode='human' needs mujoco.viewer and a display") from exc
        model = getattr(self.backend, "model", None)
        data = getattr(self.backend, "data", None)
        if model is None or data is None:
            raise RuntimeError(
                f"{type(self.backend).__name__} has no simulator to show; use 'rgb_array'"
            )
        if self._viewer is None:
            self._viewer = mujoco.viewer.launch_passive(model, data)
        self._viewer.sync()


def own_backend(
    backend: Backend | None,
    sensors: str | SensorProfile | dict[str, Any] | None,
    scene: str | None = None,
) -> Backend:
    """``backend``, or a new ``MujocoBackend`` of ``scene`` with the ``sensors`` profile."""
    if backend is not None:
        if sensors is not None:
            raise ValueError("sensors= configures the env's own backend; pass it to your backend")
        return backend
    # here, not at the top: an env on the CAN backend must not need MuJoCo installed
    from dexgrip.backends.mujoco_backend import MujocoBackend

    return MujocoBackend(scene=scene or DEFAULT_SCENE, sensors=sensors)


def _refuse_renamed(kwargs: dict[str, Any]) -> None:
    """A ``TypeError`` for a renamed keyword (naming its new name) or an unknown one."""
    for name in kwargs:
        if name in RENAMED_KWARGS:
            raise TypeError(f"SkillEnv: {name}= is renamed; use {RENAMED_KWARGS[name]}=")
    if kwargs:
        raise TypeError(f"SkillEnv got unexpected keyword arguments {sorted(kwargs)}")


def _scene_of(backend: Backend, scene: str | None) -> str:
    """The scene whose IR readings apply: ``scene``, else the backend's, else the default."""
    own = getattr(backend, "scene", None)
    if scene is not None and own is not None and scene != own:
        raise ValueError(f"scene={scene!r} but the backend runs {own!r}; pass one of them")
    name = scene or own or DEFAULT_SCENE
    if name not in IR_READINGS:
        raise ValueError(f"unknown scene {name!r}; choose one of {sorted(IR_READINGS)}")
    return name


def _finite(quat: np.ndarray) -> bool:
    return bool(np.isfinite(quat).all())
