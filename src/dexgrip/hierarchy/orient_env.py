"""``dexgrip/Orient-v0``: the paper's high-level task (section IV.B) over eight frozen skills."""

from __future__ import annotations

import os
from typing import Any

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
    N_ACTORS,
    ORIENT_REWARDS,
    ORIENT_STARTS,
    SEED_BOUND,
    SKILLS,
    VIDEO_SIZE,
)
from dexgrip.envs.actions import PAUSE_ACTION
from dexgrip.envs.levels import N_LEVELS
from dexgrip.envs.skill_env import SkillEnv, own_backend
from dexgrip.hierarchy.homing import homing_action
from dexgrip.hierarchy.observation import (
    N_STATES,
    HighLevelObserver,
    HighLevelState,
    finite_euler,
)
from dexgrip.hierarchy.options import Option, OptionSet, as_option_set
from dexgrip.rotations import random_quat

STARTS = ORIENT_STARTS
REWARDS = ORIENT_REWARDS
#: The spaces of every ``OrientEnv`` (a high-level agent must have been made for them).
ORIENT_OBSERVATION_SPACE = spaces.Discrete(N_STATES)
ORIENT_ACTION_SPACE = spaces.Discrete(len(SKILLS))


class OrientEnv(gym.Env[np.int64, np.int64]):
    """
    ## Description

    Bring the ball's target point (the logo) to the top in a defined heading, using the eight
    low-level skills as frozen high-level actions (options). Each high-level step runs one
    option on the gripper until its termination rule ends it (:mod:`dexgrip.hierarchy.options`).
    An option chosen outside its initiation set (``lift`` while the ball is held, a z twist
    while the target is not on top, any other skill while the ball is down) declines: the
    gripper holds still for one control period.
    Everything observed comes from the backend's ``GripperState`` (IR height, IMU Euler angles).

    ## Action Space

    ``Discrete(8)``, the paper's high-level actions in order:

    | action | skill | effect |
    | --- | --- | --- |
    | 0 | `lift` | lift-up |
    | 1 | `rotate_x_pos` | move quadrant 1 up (+x rotation) |
    | 2 | `rotate_y_pos` | move quadrant 2 up (+y rotation) |
    | 3 | `rotate_x_neg` | move quadrant 3 up (-x rotation) |
    | 4 | `rotate_y_neg` | move quadrant 4 up (-y rotation) |
    | 5 | `rotate_right` | turn about the vertical, clockwise |
    | 6 | `rotate_left` | turn about the vertical, anticlockwise |
    | 7 | `lower` | open the grasp = lower |

    ## Observation Space

    ``Discrete(33)`` = 3 heights (down, medium, high) x 11 orientations (quadrant 1-4 of the
    target point in the lower or upper hemisphere, on top with the heading ok / turned
    anticlockwise / turned clockwise); see
    :mod:`dexgrip.hierarchy.observation`. The quadrant comes from the IMU's Euler angles through
    eq. (2). If the IMU sends NaN, the last valid orientation is used (``info["imu_glitches"]``
    counts them); before any valid reading the ball counts as unturned. A missing IR height
    (NaN) likewise keeps the last one (``info["ir_glitches"]``); the skill's own step reports
    no turn for a step across an IMU glitch.

    ## Rewards

    ``reward="per_option"`` (default, the paper): -1 per high-level action.
    ``reward="per_step"``: -1 per low-level step, which prefers short options.
    Losing the ball from the hand ends the episode and costs ``lost_penalty`` (default 50, the
    registered episode length) on top: otherwise ending early would look cheaper than working.

    ## Starting State

    ``start="rest"`` (default): ball on the seat, fingers open; ``"grasp"``: ball held;
    ``"mixed"``: either, from the seed. The ball's orientation is uniformly random.

    ## Episode End

    Terminates on success (the ``top_ok`` state with the ball held: the IMU reads the target
    within ``top_tolerance - margin`` (10 deg) of the top and the heading within
    ``heading_tolerance - margin`` (25 deg), so that sensor errors below the margin cannot
    declare a success whose true orientation misses the 15 / 30 deg goal, and the IMU's rate
    below ``still_rate``, so that a reading its latency made stale while the ball rolls
    cannot declare it either; an option that reads the goal while the ball still turns first
    pauses for up to ``settle_steps`` control periods, so that the option does not carry the
    ball past the goal before the IMU reads it still) or when the ball is
    lost from the hand (the IR sensor stops seeing it). Truncates after ``max_episode_steps``
    high-level actions (registration default 50); an ``OrientEnv`` built directly has no
    limit (the loops of :mod:`dexgrip.training.hierarchical` then cut an episode at 1000).
    A ball dropped back on the seat does not end the episode: it must be lifted again.

    ## Info

    ``action_mask`` (0/1 per option: can it start now), ``duration`` (low-level steps of this
    option), ``low_level_steps`` (episode total),
    ``drops`` (episode total), ``dropped`` (this option), ``success``, ``high_level_state``,
    ``imu_glitches``.

    ## Arguments

    | argument | default | meaning |
    | --- | --- | --- |
    | ``options`` | hand-coded gaits | an :class:`OptionSet` or a folder saved by one |
    | ``backend`` | new ``MujocoBackend()`` | any backend |
    | ``start`` | ``"rest"`` | ``"rest"``, ``"grasp"`` or ``"mixed"`` |
    | ``reward`` | ``"per_option"`` | ``"per_option"`` or ``"per_step"`` |
    | ``top_tolerance``, ``heading_tolerance``, ``heading`` | 15, 30, 0 deg | the goal |
    | ``high_height`` | 0.100 m | IR height above which the ball is ``high`` |
    | ``margin`` | 5 deg | hysteresis of the on-top and heading-ok states |
    | ``quadrant_margin`` | 0 deg | hysteresis of the quadrants (past the diagonals) |
    | ``lost_penalty`` | 50 | extra cost of losing the ball |
    | ``still_rate`` | 30 deg/s | a success is declared only while the IMU's rate is below it |
    | ``settle_steps`` | 2 | pauses an option makes while the goal is read but the ball turns |
    | ``skill_kwargs`` | {} | passed to every :class:`SkillEnv` (lift_height, max_height, ...) |
    | ``sensors`` | ``"ideal"`` | sensor profile of the env's own ``MujocoBackend`` |
    | ``randomize`` | None | a new gripper drawn at every reset (see ``SkillEnv``) |

    ## Version History

    * v0: initial version; an option that reads the goal while the ball still turns now
      pauses (``settle_steps``, default 2) before its gait goes on.
    """

    # not a ClassVar: gymnasium.Env declares metadata an instance variable
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 5}  # noqa: RUF012

    def __init__(
        self,
        options: OptionSet | str | os.PathLike[str] | None = None,
        *,
        backend: Backend | None = None,
        start: str = "rest",
        reward: str = "per_option",
        top_tolerance: float = 15.0,
        heading_tolerance: float = 30.0,
        heading: float = 0.0,
        high_height: float = 0.100,
        margin: float = 5.0,
        quadrant_margin: float = 0.0,
        lost_penalty: float = 50.0,
        still_rate: float = 30.0,
        settle_steps: int = 2,
        skill_kwargs: dict[str, Any] | None = None,
        sensors: str | SensorProfile | dict[str, Any] | None = None,
        randomize: bool | str | dict[str, Any] | PhysicsRanges | None = None,
        render_mode: str | None = None,
    ) -> None:
        if start not in STARTS:
            raise ValueError(f"unknown start {start!r}; choose one of {STARTS}")
        if reward not in REWARDS:
            raise ValueError(f"unknown reward {reward!r}; choose one of {REWARDS}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; use 'rgb_array'")
        self.option_set = as_option_set(options)
        self._owns_backend = backend is None
        self.backend = backend = own_backend(backend, sensors)
        self.randomize = physics_ranges(randomize)
        require_randomizable(backend, self.randomize)
        self.physics: dict[str, Any] | None = None
        kwargs = dict(skill_kwargs or {})
        self.skill_envs = [SkillEnv(s, backend=backend, **kwargs) for s in SKILLS]
        first = self.skill_envs[0]
        if first.lift_sign != 1:
            self.close()
            raise ValueError(
                f"OrientEnv needs a scene in which lifting raises the IR reading (upright); "
                f"{first.scene!r} has lift_sign {first.lift_sign}"
            )
        #: commanded levels of the grasp posture, where skills start (``Option.stop_at_home``,
        #: ``Option.home_at_end``)
        home = backend.posture_targets("grasp")
        if home is None:  # a backend that cannot tell: ask it to take the posture once
            home = backend.reset("grasp").actor_targets
        self.home_levels = first.grid.nearest(home)
        self.observer = HighLevelObserver(
            lift_height=first.lift_height,
            high_height=high_height,
            top_tolerance=top_tolerance,
            heading_tolerance=heading_tolerance,
            heading=heading,
            margin=margin,
            quadrant_margin=quadrant_margin,
            height_margin=first.drop_margin,
        )
        self.max_height = first.max_height
        if not (lost_penalty >= 0 and np.isfinite(lost_penalty)):
            raise ValueError(f"lost_penalty={lost_penalty!r} must be a finite number >= 0")
        self.lost_penalty = float(lost_penalty)
        if not (np.isfinite(still_rate) and still_rate > 0):
            raise ValueError(f"still_rate={still_rate!r} must be a finite number > 0 deg/s")
        self.still_rate = float(np.radians(still_rate))  # rad/s
        if isinstance(settle_steps, bool) or not (
            isinstance(settle_steps, int | np.integer) and settle_steps >= 0
        ):
            raise ValueError(f"settle_steps={settle_steps!r} must be a whole number >= 0")
        self.settle_steps = int(settle_steps)
        self._still = True
        self.start = start
        self.reward_mode = reward
        self.render_mode = render_mode
        # own instances (a space holds its own sampling RNG), equal to the module's
        self.action_space = spaces.Discrete(ORIENT_ACTION_SPACE.n)
        self.observation_space = spaces.Discrete(ORIENT_OBSERVATION_SPACE.n)
        self._hl: HighLevelState | None = None
        self._reading: GripperState | None = None
        self._last_euler: np.ndarray | None = None
        self._last_height = 0.0
        self._counters = {"low_level_steps": 0, "drops": 0, "imu_glitches": 0, "ir_glitches": 0}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        """``options``: ``{"start": ..., "ball_quat": (w, x, y, z)}`` override the start."""
        super().reset(seed=seed)
        options = options or {}
        start = options.get("start", self.start)
        if start not in STARTS:
            raise ValueError(f"unknown start {start!r}; choose one of {STARTS}")
        if start == "mixed":
            start = "rest" if self.np_random.random() < 0.5 else "grasp"
        quat = options.get("ball_quat")
        if quat is None:
            quat = random_quat(self.np_random)
        if self.randomize is not None:
            self.physics = draw_physics(self.backend, self.randomize, self.np_random)
        state = self.backend.reset(
            start, ball_quat=quat, seed=int(self.np_random.integers(SEED_BOUND))
        )
        self._reading = state
        self._last_euler = None
        self._last_height = 0.0
        self._counters = {"low_level_steps": 0, "drops": 0, "imu_glitches": 0, "ir_glitches": 0}
        self._hl = None
        self._hl = self._observe(state.ball_height, state.ball_euler, state.gyro)
        info = self._info(0, False)
        if self.physics is not None:
            info["physics"] = self.physics
        return np.int64(self._hl.index), info

    def step(self, action: np.int64 | int) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        if self._hl is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in Discrete(8); see dexgrip.SKILLS")
        option = self.option_set[int(action)]
        env = self.skill_envs[int(action)]
        obs, info = env.continue_episode()
        before = self._hl
        if not option.can_start(before.held, before.on_top):
            _, _, info, hl = self._step_observed(env, PAUSE_ACTION)  # declined: hold one period
            steps, fell = 1, False
        else:
            steps, hl, fell, info = self._run_option(option, env, obs, info, before)
        self._reading = env.reading
        height = float(info["height"])
        lost = self._lost(height)
        dropped = lost or fell or (before.held and not hl.held and option.skill != "lower")
        self._counters["low_level_steps"] += steps
        self._counters["drops"] += int(dropped)
        self._hl = hl
        success = self._success(hl) and not lost
        reward = -1.0 if self.reward_mode == "per_option" else -float(steps)
        if lost:
            reward -= self.lost_penalty
        info = self._info(steps, dropped)
        info["height"] = height
        return np.int64(hl.index), reward, bool(success or lost), False, info

    @property
    def reading(self) -> GripperState | None:
        """The backend reading at the end of the latest high-level step (or reset)."""
        return self._reading

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.backend.render(*VIDEO_SIZE)

    def close(self) -> None:
        for env in self.skill_envs:
            env.close()
        if self._owns_backend:
            self.backend.close()

    # --- internals ------------------------------------------------------------------------
    def _run_option(
        self,
        option: Option,
        env: SkillEnv,
        obs: np.ndarray,
        info: dict[str, Any],
        before: HighLevelState,
    ) -> tuple[int, HighLevelState, bool, dict[str, Any]]:
        """Run one option to its termination; returns the low-level steps (the policy's actions,
        its settling pauses and its homing steps), final state, fell, last info."""
        option.begin()
        hl, steps, acted, fell, ended = before, 0, 0, False, False
        while True:  # acted: the policy's actions, on which its cycle and max_steps count
            action = option.act(option.policy_observation(obs, info))
            obs, terminated, info, hl = self._step_observed(env, action)
            steps, acted = steps + 1, acted + 1
            at_home = bool(np.array_equal(info["levels"], self.home_levels))
            fell = fell or bool(info["dropped"])  # dropped / lost, or lower fell
            if self.settle_steps and self.observer.success(hl) and not (self._still or terminated):
                pauses, obs, hl, info, terminated = self._settle(env)  # at the goal, turning
                steps += pauses
                fell = fell or bool(info["dropped"])
            if self._done(hl, info):
                break
            ended = ended or terminated  # the skill's episode ended (a drop, or lower is down)
            if ended:  # finish the gait's cycle (in the air after a drop), then stop
                cycle_done = acted % option.quantum == 0 and (at_home or not option.stop_at_home)
                if cycle_done or acted >= option.max_steps:
                    break
                continue
            if acted >= option.max_steps:
                break
            to_top = hl.on_top and not before.on_top
            if hl.index != before.index and option.may_stop(
                acted, at_home=at_home, to_top=to_top, beside_top=option.passes_beside_top(hl)
            ):
                break
        if option.home_at_end and hl.held and not (ended or at_home or self._done(hl, info)):
            for _ in range(N_ACTORS * (N_LEVELS - 1)):  # each homing step is >= 1 level closer
                homing = homing_action(info["levels"], self.home_levels, env.mapping.deltas)
                if homing is None:
                    break
                _, terminated, info, hl = self._step_observed(env, homing)
                steps += 1
                fell = fell or bool(info["dropped"])
                if terminated or self._done(hl, info):
                    break
        return steps, hl, fell, info

    def _settle(
        self, env: SkillEnv
    ) -> tuple[int, np.ndarray, HighLevelState, dict[str, Any], bool]:
        """Pause for up to ``settle_steps`` control periods while the sensors read the goal but
        the ball still turns, so that the option does not carry it out of the goal before the
        IMU reads it still. Returns the pauses, the last observation, state and info, and
        whether the skill's episode ended."""
        pauses = 0
        while True:
            obs, terminated, info, hl = self._step_observed(env, PAUSE_ACTION)
            pauses += 1
            done = terminated or self._still or not self.observer.success(hl)
            if done or pauses == self.settle_steps:
                return pauses, obs, hl, info, terminated

    def _step_observed(
        self, env: SkillEnv, action: int
    ) -> tuple[np.ndarray, bool, dict[str, Any], HighLevelState]:
        """One low-level step of ``env``: its observation, whether its episode ended, its info
        and the high-level state read after it (kept as the latest)."""
        obs, _, terminated, _, info = env.step(action)
        self._hl = self._observe(info["height"], info["ball_euler"], info["gyro"])
        return obs, terminated, info, self._hl

    def _done(self, hl: HighLevelState, info: dict[str, Any]) -> bool:
        """Whether the episode ends here: the ball lost, or the goal reached."""
        return self._lost(info["height"]) or self._success(hl)

    def _success(self, hl: HighLevelState) -> bool:
        """The goal state, read while the ball is still: a reading the IMU's latency makes
        stale while the ball rolls cannot declare it."""
        return self.observer.success(hl) and self._still

    def _observe(
        self, height: float, euler: np.ndarray, gyro: np.ndarray | None = None
    ) -> HighLevelState:
        self._still = gyro is None or bool(np.linalg.norm(gyro) <= self.still_rate)  # NaN: no
        euler, glitch = finite_euler(euler, self._last_euler)
        if glitch:
            self._counters["imu_glitches"] += 1
        else:
            self._last_euler = euler
        if not np.isfinite(height):  # no IR reading: keep the last one
            self._counters["ir_glitches"] += 1
            height = self._last_height
        self._last_height = float(height)
        return self.observer.observe(height, euler, previous=self._hl)

    def _lost(self, height: float) -> bool:
        return height > self.max_height

    def action_mask(self) -> np.ndarray:
        """0/1 per option: whether it can start now (its initiation set holds the state)."""
        held = self._hl is not None and self._hl.held
        on_top = self._hl is not None and self._hl.on_top
        return np.array([o.can_start(held, on_top) for o in self.option_set], dtype=np.int8)

    def _info(self, duration: int, dropped: bool) -> dict[str, Any]:
        hl = self._hl if self._hl is not None else self.observer.observe(0.0, np.zeros(3))
        return {
            "action_mask": self.action_mask(),
            "duration": duration,
            "dropped": dropped,
            "success": self._success(hl),
            "high_level_state": (hl.height, hl.orientation),
            "elevation": hl.elevation,
            "heading_error": hl.heading_error,
            **self._counters,
        }
