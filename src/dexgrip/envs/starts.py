"""The start distribution of skill training: where each episode of a skill begins.

In the hierarchy a skill must work from wherever the previous option left the fingers and the
ball. :class:`SkillStarts` draws each episode's start from (in this order of draws):

- **continue** (``continue_prob``, after a truncated episode that still held the ball, at most
  ``max_continues`` times in a row): no reset, the skill's own end state;
- **task** (``task_prob``): where the hierarchy would hand the ball to the skill, played by a
  ``task_start`` callable given from outside (the hierarchy lives above this layer; see
  :mod:`dexgrip.training.skill_training_env`);
- **chain** (``chain_prob``): where another skill's hand-coded gait left the ball after
  ``1..chain_steps`` actions on the same gripper (``SkillEnv.continue_episode``);
- **fresh**: the skill's own start posture after ``0..warmup_steps`` random actions.

All draws come from the wrapper's own generator, seeded by ``reset(seed=...)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skill_env import SEED_BOUND, SkillEnv
from dexgrip.envs.skills import ROTATIONS

__all__ = [
    "CHAIN_STEPS",
    "MAX_CONTINUES",
    "START_RETRIES",
    "TASK_OPTIONS",
    "SkillStarts",
    "TaskStart",
    "start_env_kwargs",
]

#: Defaults of the starts (also ``SkillTrainingConfig``'s field defaults): most actions of a
#: predecessor's gait, most options after the lift in a task start, longest run of continued
#: episodes.
CHAIN_STEPS = 30
TASK_OPTIONS = 3
MAX_CONTINUES = 3
#: A task or chained start that loses the ball is redrawn this many times, then the next kind.
START_RETRIES = 5
#: Actions of ``lower`` as a predecessor: enough to put the ball down on the seat.
LOWER_CHAIN_STEPS = 60
#: Actions ``lift`` plays as a predecessor before its ``0..chain_steps`` extra ones.
LIFT_CHAIN_MIN_STEPS = 10

#: ``task_start(rng) -> held``: play the hierarchy on the skill env's backend up to a
#: hand-over; True if the skill may continue from there (ball in the hand, task not done).
TaskStart = Callable[[np.random.Generator], bool]


def start_env_kwargs(env: SkillEnv) -> dict[str, Any]:
    """``env``'s thresholds (m), for the envs that prepare its starts on its backend."""
    return {
        "lift_height": env.lift_height,
        "max_height": env.max_height,
        "bottom_height": env.bottom_height,
    }


class SkillStarts(gym.Wrapper):
    """Varied starts of a wrapped :class:`SkillEnv` (module docstring).

    Predecessors of a chained start: the other rotations and ``lift`` for the rotations and
    ``lower``; ``lower`` (played until the ball is down) for ``lift``. ``info["start"]`` names
    the start: ``"fresh"``, ``"continue"``, ``"task"`` or the predecessor skill. ``task_start``
    (needed when ``task_prob > 0``) may have a ``close()``, called with the wrapper's.
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        warmup_steps: int = 0,
        chain_prob: float = 0.0,
        chain_steps: int = CHAIN_STEPS,
        task_prob: float = 0.0,
        task_start: TaskStart | None = None,
        continue_prob: float = 0.0,
        max_continues: int = MAX_CONTINUES,
    ) -> None:
        super().__init__(env)
        skill_env = env.unwrapped
        if not isinstance(skill_env, SkillEnv):
            raise TypeError(f"SkillStarts wraps a SkillEnv, got {type(skill_env).__name__}")
        if not (math.isfinite(task_prob) and 0.0 <= task_prob <= 1.0):
            raise ValueError(f"task_prob must lie in [0, 1], got {task_prob!r}")
        if task_prob > 0 and task_start is None:
            raise ValueError("task_prob > 0 needs a task_start that plays the hierarchy")
        self.skill_env: SkillEnv = skill_env
        self.warmup_steps = int(warmup_steps)
        self.chain_prob = float(chain_prob)
        self.chain_steps = int(chain_steps)
        self.task_prob = float(task_prob)
        self.task_start = task_start
        self.continue_prob = float(continue_prob)
        self.max_continues = int(max_continues)
        self._alive = False
        self._continues = 0
        skill = skill_env.skill
        if skill == "lift":
            self.predecessors: tuple[str, ...] = ("lower",)
        else:
            self.predecessors = ("lift", *(s for s in ROTATIONS if s != skill))
        self._pred_envs: dict[str, SkillEnv] = {}
        self._rng = np.random.default_rng()

    def _pred_env(self, name: str) -> SkillEnv:
        env = self._pred_envs.get(name)
        if env is None:
            kw = start_env_kwargs(self.skill_env)
            env = SkillEnv(name, backend=self.skill_env.backend, **kw)
            self._pred_envs[name] = env
        return env

    def _chain_length(self, name: str) -> int:
        if name == "lower":
            return LOWER_CHAIN_STEPS
        if name == "lift":
            return LIFT_CHAIN_MIN_STEPS + int(self._rng.integers(self.chain_steps + 1))
        return 1 + int(self._rng.integers(self.chain_steps))

    def _chain(self) -> str | None:
        """Play a predecessor gait; its name if the ball ends as it should, else None."""
        name = self.predecessors[int(self._rng.integers(len(self.predecessors)))]
        env = self._pred_env(name)
        policy = HandCodedSkill(name)
        obs, _ = env.reset(seed=int(self._rng.integers(SEED_BOUND)))
        policy.reset()
        for _ in range(self._chain_length(name)):
            obs, _, term, _, info = env.step(policy.act(obs))
            if info["dropped"]:
                return None
            if term:
                break
        if name == "lower" and not info["touching_bottom"]:
            return None
        if name != "lower" and not self.skill_env.ball_in_hand(info["height"]):
            return None
        return name

    def _continued(self, alive: bool) -> tuple[Any, dict[str, Any]] | None:
        """A continued start if one is drawn and the ball is still held, else None."""
        if not (
            alive
            and self.continue_prob > 0
            and self._continues < self.max_continues
            and self.skill_env.skill != "lift"
            and self._rng.random() < self.continue_prob
        ):
            return None
        obs, info = self.skill_env.continue_episode()
        if not self.skill_env.ball_held:
            return None
        self._continues += 1
        return obs, {**info, "start": "continue"}

    def _prepared(self) -> tuple[Any, dict[str, Any]] | None:
        """A task or chained start, drawn and played, or None."""
        if self.task_prob > 0 and self._rng.random() < self.task_prob:
            assert self.task_start is not None  # checked in __init__
            for _ in range(START_RETRIES):
                if self.task_start(self._rng):
                    obs, info = self.skill_env.continue_episode()
                    return obs, {**info, "start": "task"}
        if self.chain_prob > 0 and self._rng.random() < self.chain_prob:
            for _ in range(START_RETRIES):
                name = self._chain()
                if name is not None:
                    obs, info = self.skill_env.continue_episode()
                    return obs, {**info, "start": name}
        return None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._alive = False
        alive, self._alive = self._alive, False
        started = self._continued(alive)
        if started is not None:
            return started
        self._continues = 0
        started = self._prepared()
        if started is not None:
            return started
        warm = int(self._rng.integers(self.warmup_steps + 1)) if self.warmup_steps else 0
        opts = dict(options or {})
        opts.setdefault("warmup_steps", warm)
        obs, info = self.env.reset(seed=int(self._rng.integers(SEED_BOUND)), options=opts)
        info["start"] = "fresh"
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, term, trunc, info = self.env.step(action)
        self._alive = not term
        return obs, reward, term, trunc, info

    def close(self) -> None:
        for env in self._pred_envs.values():
            env.close()
        close = getattr(self.task_start, "close", None)
        if callable(close):
            close()  # shares the backend, which it does not own
        super().close()
