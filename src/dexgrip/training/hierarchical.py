"""Training and evaluation loops for the high-level orientation task (Fig. 7 of the paper).

They work like :func:`dexgrip.training.train` but pass each option's duration to agents whose
``step`` takes one (SMDP Q-learning) and record what the paper reports per episode: high-level
actions, low-level actions, drops and success.
"""

from __future__ import annotations

import copy
import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip.agents.smdp import SMDPDynaQ, SMDPQLearning
from dexgrip.hierarchy.observation import HighLevelObserver
from dexgrip.hierarchy.symmetry import mirror_symmetry
from dexgrip.training.truth import true_success


@dataclass(frozen=True)
class OrientEpisodes:
    """Per-episode results (numpy arrays, one entry per episode)."""

    high_level_actions: np.ndarray
    low_level_actions: np.ndarray
    drops: np.ndarray
    success: np.ndarray
    returns: np.ndarray
    greedy_changes: np.ndarray  # states visited (or their images) whose greedy action changed
    #: 1.0 / 0.0 where the ground truth scored the episode's end, NaN where it could not
    true_success: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.true_success is None:
            object.__setattr__(self, "true_success", np.full(self.success.size, np.nan))

    def __len__(self) -> int:
        return int(self.success.size)

    def _truth(self) -> np.ndarray:
        """``true_success`` as an array (``__post_init__`` fills a missing one with NaN)."""
        if self.true_success is None:
            return np.full(self.success.size, np.nan)
        return self.true_success

    @classmethod
    def from_rows(cls, rows: list[list[Any]] | list[tuple[Any, ...]]) -> OrientEpisodes:
        """From rows of (high-level, low-level, drops, success, return, greedy changes[, true
        success]); rows without the last column (older files) score it NaN."""
        if any(len(r) not in (6, 7) for r in rows):
            raise ValueError("episode rows must have 6 or 7 columns")
        full = [list(r) + [None] * (7 - len(r)) for r in rows]  # a resumed older checkpoint
        cols: list[tuple[Any, ...]] = list(zip(*full, strict=True)) if full else [()] * 7
        truth = cols[6]
        return cls(
            high_level_actions=np.asarray(cols[0], dtype=np.int64),
            low_level_actions=np.asarray(cols[1], dtype=np.int64),
            drops=np.asarray(cols[2], dtype=np.int64),
            success=np.asarray(cols[3], dtype=bool),
            returns=np.asarray(cols[4], dtype=np.float64),
            greedy_changes=np.asarray(cols[5], dtype=np.int64),
            true_success=np.array([math.nan if v is None else float(v) for v in truth]),
        )

    def rows(self) -> list[list[Any]]:
        """One row per episode, the inverse of :meth:`from_rows` (for CSV and checkpoints)."""
        return [
            [
                int(self.high_level_actions[k]),
                int(self.low_level_actions[k]),
                int(self.drops[k]),
                bool(self.success[k]),
                float(self.returns[k]),
                int(self.greedy_changes[k]),
                _truth_cell(self._truth()[k]),
            ]
            for k in range(len(self))
        ]

    #: Episodes without a change that count as "stable" (:attr:`stable_after`).
    STABLE_WINDOW: int = 10

    @property
    def stable_after(self) -> int | None:
        """Episodes until the greedy policy first held for :attr:`STABLE_WINDOW` episodes in a
        row (no change of its action in any state the agent visited, nor in their images
        under the agent's symmetries, which learn from the same tries); ``None`` when it never
        did (also when there were fewer episodes than that). A late flip between two near-equal
        options does not reset it; see :attr:`last_change` for the last change of all."""
        changed = self.greedy_changes > 0
        for start in range(changed.size - self.STABLE_WINDOW + 1):
            if not changed[start : start + self.STABLE_WINDOW].any():
                return start
        return None

    @property
    def last_change(self) -> int:
        """Episodes after which the greedy policy never changed again (0 if it never did)."""
        changed = np.flatnonzero(self.greedy_changes)
        return int(changed[-1] + 1) if changed.size else 0

    def summary(self) -> dict[str, float | None]:
        """The headline numbers: success rate, medians, drops per attempt."""
        n = max(len(self), 1)
        return {
            "episodes": len(self),
            "success_rate": float(self.success.mean()) if len(self) else 0.0,
            "median_high_level_actions": float(np.median(self.high_level_actions))
            if len(self)
            else 0.0,
            "median_low_level_actions": float(np.median(self.low_level_actions))
            if len(self)
            else 0.0,
            "drop_rate": float(self.drops.sum() / n),
            "true_success_rate": self.true_success_rate,
        }

    @property
    def true_success_rate(self) -> float | None:
        """Share of episodes truly ending in the goal (None when none could be scored)."""
        truth = self._truth()
        scored = truth[np.isfinite(truth)]
        return float(scored.mean()) if scored.size else None


def _truth_cell(value: float) -> bool | None:
    return None if not math.isfinite(value) else bool(value)


@dataclass(frozen=True)
class OrientEpisodeStats:
    """One finished high-level episode, as passed to a callback."""

    episode: int
    high_level_actions: int
    low_level_actions: int
    drops: int
    success: bool


def _accepts(method: Any, name: str) -> bool:
    try:
        return name in inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False


def _greedy_policy(agent: Any, n_states: int) -> np.ndarray:
    q = getattr(agent, "greedy_values", None) or getattr(agent, "q_values", None)
    if q is None:
        return np.array([agent.act(s, greedy=True) for s in range(n_states)])
    return np.array([int(np.argmax(q(s))) for s in range(n_states)])


def run_orient_episode(
    env: Any,
    agent: Any,
    *,
    learn: bool,
    seed: int | None = None,
    visited: set[int] | None = None,
    max_steps: int = 1000,
) -> tuple[float, int, dict[str, Any]]:
    """One high-level episode; returns ``(return, high-level actions, last info)``.

    ``visited``, if given, collects the observations the agent acted in. After ``max_steps``
    high-level actions the episode is truncated even if the env did not end it (a guard for
    an ``OrientEnv`` built directly, without the 50-action limit of ``gym.make``).
    """
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    obs, info = env.reset(seed=seed)
    if visited is not None:
        visited.add(int(obs))
    masks = "action_mask" in info and _accepts(agent.act, "action_mask")

    def extra(info: dict[str, Any], *, duration: bool) -> dict[str, Any]:
        kwargs: dict[str, Any] = {}
        if masks:
            kwargs["action_mask"] = info["action_mask"]
        if duration and _accepts(agent.step, "duration"):
            kwargs["duration"] = info["duration"]
        return kwargs

    total, steps = 0.0, 0
    if learn:
        action = agent.start(obs, **extra(info, duration=False))
    else:
        action = agent.act(obs, greedy=True, **extra(info, duration=False))
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        truncated = bool(truncated) or (steps >= max_steps and not terminated)
        total += float(reward)
        if visited is not None:
            visited.add(int(obs))
        if learn:
            action = agent.step(reward, obs, terminated, truncated, **extra(info, duration=True))
        elif not (terminated or truncated):
            action = agent.act(obs, greedy=True, **extra(info, duration=False))
        if terminated or truncated:
            return total, steps, info


def _loop(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    learn: bool,
    callback: Callable[[OrientEpisodeStats], bool | None] | None,
) -> OrientEpisodes:
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    n_states = int(env.observation_space.n)
    rows: list[tuple[int, int, int, bool, float, int, bool | None]] = []
    policy = _greedy_policy(agent, n_states) if learn else None
    for i in range(episodes):
        visited: set[int] = set()
        ret, hl, info = run_orient_episode(
            env, agent, learn=learn, seed=seed if i == 0 else None, visited=visited
        )
        changes = 0
        if learn:
            new = _greedy_policy(agent, n_states)
            seen = np.zeros(n_states, dtype=bool)
            states = np.fromiter(visited, dtype=np.int64)
            seen[states] = True
            for g in getattr(agent, "symmetries", ()):  # their images learned from the visits
                seen[g.states[states]] = True
            changes = int(np.count_nonzero((new != policy) & seen))
            policy = new
        rows.append(
            (
                hl,
                int(info["low_level_steps"]),
                int(info["drops"]),
                bool(info["success"]),
                ret,
                changes,
                true_success(env),
            )
        )
        stats = OrientEpisodeStats(i, hl, rows[-1][1], rows[-1][2], rows[-1][3])
        if callback is not None and callback(stats) is False:
            break
    return OrientEpisodes.from_rows(rows)


def train_orient(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    callback: Callable[[OrientEpisodeStats], bool | None] | None = None,
) -> OrientEpisodes:
    """Train a high-level agent; ``callback`` returning False stops early."""
    return _loop(env, agent, episodes, seed=seed, learn=True, callback=callback)


def evaluate_orient(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    callback: Callable[[OrientEpisodeStats], bool | None] | None = None,
) -> OrientEpisodes:
    """Run the greedy high-level policy for ``episodes`` random starts without learning."""
    return _loop(env, agent, episodes, seed=seed, learn=False, callback=callback)


def check_greedy(
    env: Any,
    agent: Any,
    episodes: int,
    *,
    seed: int | None,
    min_success: float = 0.95,
) -> tuple[int, int, float]:
    """Run the greedy policy of a copy of ``agent`` (its tables and RNG stay untouched) for
    ``episodes`` starts of ``env`` (the same starts for the same ``seed``); returns
    ``(successes, attempts, median low-level actions of the attempts)``. It stops as soon as
    more episodes failed than ``min_success`` allows, so a check of a bad policy is cheap
    (``attempts < episodes`` then)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    allowed_failures = episodes - _successes_needed(min_success, episodes)
    failures = 0

    def stop_when_out_of_reach(stats: OrientEpisodeStats) -> bool:
        nonlocal failures
        failures += not stats.success
        return failures <= allowed_failures

    res = evaluate_orient(
        env, copy.deepcopy(agent), episodes, seed=seed, callback=stop_when_out_of_reach
    )
    return int(res.success.sum()), len(res), float(np.median(res.low_level_actions))


def _successes_needed(min_success: float, episodes: int) -> int:
    return math.ceil(min_success * episodes - 1e-9)  # 0.95 * 20 is 19.000000000000004


def robust_after(
    checks: Sequence[Sequence[float]], episodes: int, min_success: float = 0.95
) -> int | None:
    """Training episodes after which every later check of the greedy policy succeeded in at
    least ``min_success`` of its ``episodes`` starts (the paper's "robust after ~15
    episodes"); ``None`` when the last check failed or there was none.

    ``checks``: rows ``(training episodes done, successes, ...)``, as :func:`check_greedy`
    gives them after the episode count.
    """
    needed = _successes_needed(min_success, episodes)
    first: int | None = None
    for done, successes, *_ in checks:
        if successes >= needed:
            first = int(done) if first is None else first
        else:
            first = None
    return first


ORIENT_ALGORITHMS = ("SMDPDynaQ", "SMDPQLearning")


@dataclass(frozen=True)
class OrientTrainingConfig:
    """Hyper-parameters of high-level learning over the eight options.

    Attributes:
        algorithm: ``"SMDPDynaQ"`` (model-based, the default) or ``"SMDPQLearning"``.
        episodes: high-level training episodes.
        alpha: step size of the SMDP Q-learning update.
        gamma: discount per low-level step (an option of tau steps discounts by gamma**tau).
        epsilon: exploration rate of the epsilon-greedy behaviour policy.
        q_init: initial Q values (0 is optimistic: rewards are negative).
        start: ``"rest"``, ``"grasp"`` or ``"mixed"`` start postures.
        reward: ``"per_step"`` (default: -1 per low-level step, so an option costs its
            duration) or ``"per_option"`` (the paper: -1 per high-level action). Per step, the
            high level prefers the options that cost fewer low-level actions.
        eval_episodes: greedy evaluation episodes on new random orientations. A drop rate
            target of 0.5% needs about 1000 of them: at 200, one drop is already 0.5%.
        known_after: SMDPDynaQ only: tries before an option's model is trusted.
        bonus: SMDPDynaQ only: exploration bonus ``bonus / sqrt(tries)`` added to known
            options' rewards when choosing what to try (0 = none). 10 (in low-level steps):
            an option a few tries made look worse by up to that much is tried again, so an
            unlucky first try (a twist that wobbled the target off the top) is not final.
        symmetry: SMDPDynaQ only: when every option is a hand-coded gait, count each
            transition also as a sample of its mirror image
            (:func:`dexgrip.hierarchy.symmetry.mirror_symmetry`; the gripper and its gaits
            are mirror symmetric, a learned option is not), so each try teaches two
            state-option pairs.
        margin: hysteresis (deg) of the on-top and heading-ok states (``OrientEnv``).
        quadrant_margin: hysteresis (deg) of the quadrants (``OrientEnv``).
        check_every: training episodes between checks of the greedy policy on fixed starts
            (:func:`check_greedy`, for :func:`robust_after`); 0 = no checks.
        check_episodes: starts per check (the same ones every time).
        seed: seed of the agent and the env.
    """

    algorithm: str = "SMDPDynaQ"
    episodes: int = 60
    alpha: float = 0.3
    gamma: float = 1.0
    epsilon: float = 0.1
    q_init: float = 0.0
    start: str = "rest"
    reward: str = "per_step"
    eval_episodes: int = 1000
    known_after: int = 3
    bonus: float = 10.0
    symmetry: bool = True
    margin: float = 5.0
    quadrant_margin: float = 0.0
    check_every: int = 2
    check_episodes: int = 20
    seed: int = 0

    def margins(self) -> dict[str, float]:
        """``OrientEnv`` keywords of the high-level state's hysteresis (deg)."""
        return {"margin": self.margin, "quadrant_margin": self.quadrant_margin}

    def __post_init__(self) -> None:
        if self.algorithm not in ORIENT_ALGORITHMS:
            raise ValueError(f"algorithm={self.algorithm!r} is not one of {ORIENT_ALGORITHMS}")
        if self.known_after < 1:
            raise ValueError(f"known_after={self.known_after} must be >= 1")
        if not (math.isfinite(self.bonus) and self.bonus >= 0):
            raise ValueError(f"bonus={self.bonus!r} must be a finite number >= 0")
        # the env's own checks, before anything is trained
        HighLevelObserver(margin=self.margin, quadrant_margin=self.quadrant_margin)
        if self.check_every < 0 or self.check_episodes < 1:
            raise ValueError(
                f"check_every={self.check_every} must be >= 0 and "
                f"check_episodes={self.check_episodes} >= 1"
            )
        if self.episodes < 0 or self.eval_episodes < 0:
            raise ValueError(
                f"episodes={self.episodes} and eval_episodes={self.eval_episodes} must be >= 0"
            )
        for name in ("alpha", "gamma", "epsilon"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise ValueError(f"{name}={value!r} must be in [0, 1]")
        if not math.isfinite(self.q_init):  # config.json could not store it
            raise ValueError(f"q_init={self.q_init!r} must be a finite number")


def make_orient_agent(env: Any, config: OrientTrainingConfig) -> Any:
    """The high-level agent of ``config`` for an ``OrientEnv``'s spaces."""
    kwargs: dict[str, Any] = {
        "alpha": config.alpha,
        "gamma": config.gamma,
        "epsilon": config.epsilon,
        "q_init": config.q_init,
        "seed": config.seed,
    }
    if config.algorithm == "SMDPDynaQ":
        base = env.unwrapped
        mirror = mirror_symmetry(base.observer, base.option_set) if config.symmetry else None
        return SMDPDynaQ(
            env.observation_space,
            env.action_space,
            known_after=config.known_after,
            bonus=config.bonus,
            symmetries=() if mirror is None else (mirror,),
            **kwargs,
        )
    return SMDPQLearning(env.observation_space, env.action_space, **kwargs)


def orient_env_kwargs(config: OrientTrainingConfig) -> dict[str, Any]:
    """``dexgrip/Orient-v0`` keywords of ``config``: the start, the reward and the margins."""
    return {"start": config.start, "reward": config.reward, **config.margins()}


def make_orient_env(options: Any, config: OrientTrainingConfig, **kwargs: Any) -> Any:
    """``gym.make("dexgrip/Orient-v0")`` with the start, reward and margins of ``config``."""
    return gym.make("dexgrip/Orient-v0", options=options, **orient_env_kwargs(config), **kwargs)
