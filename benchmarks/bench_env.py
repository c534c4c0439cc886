"""Skill env throughput against raw ``mj_step`` over the same substeps, side by side.

    python benchmarks/bench_env.py [--steps 2000] [--repeats 5] [--chunk 50] [--skill rotate_right]

The env runs random actions; after each chunk of them the same physics (the chunk's starting
state, the states at resets, the controls, the substeps) is replayed with bare ``mj_step``
calls, so that the machine's load hits both sides alike. Efficiency = raw replay time / env
time (1.0 = the env adds nothing to the physics). Low-level actions per wall-clock second are
compared with the real gripper's ~2 actions/s (the paper: 60 actions in ~30 s).

The floor is the same measurement of the env with its step cut down to what any env over
this backend does: apply the action (levels, checked targets) and step the physics, with no
reading, reward, observation or info; its episodes end after as many actions as the full
env's did, so it resets as often. Runs of the two alternate.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.backends import MujocoBackend

REAL_GRIPPER_ACTIONS_PER_S = 2.0


def full_state(backend: MujocoBackend) -> np.ndarray:
    """The physics' whole integration state (positions, velocities, activations, warm start)."""
    m, d = backend.model, backend.data
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return state


def env_chunk(env: gym.Env, actions: np.ndarray) -> tuple[float, list]:
    """Time env steps of ``actions``; record what the physics was given."""
    backend = env.unwrapped.backend
    trace: list = []  # ("step", ctrl) or ("reset", the whole state after the reset)
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(int(a))
        trace.append(("step", backend.data.ctrl.copy()))
        if term or trunc:
            env.reset()
            trace.append(("reset", full_state(backend)))
    return time.perf_counter() - start, trace


def raw_replay(backend: MujocoBackend, trace: list, start_state: np.ndarray) -> float:
    """Time the same physics with bare mj_step calls: same states, controls and substeps."""
    m, d = backend.model, backend.data
    mujoco.mj_setState(m, d, start_state, mujoco.mjtState.mjSTATE_INTEGRATION)
    start = time.perf_counter()
    for entry in trace:
        if entry[0] == "step":
            d.ctrl[:] = entry[1]
            mujoco.mj_step(m, d, nstep=backend.substeps)
        else:
            mujoco.mj_setState(m, d, entry[1], mujoco.mjtState.mjSTATE_INTEGRATION)
            mujoco.mj_forward(m, d)
    return time.perf_counter() - start


def env_and_raw(
    env: gym.Env, n_steps: int, chunk: int, rng: np.random.Generator
) -> tuple[float, float, list[int]]:
    """Env time, raw replay time and the episodes' lengths (actions) of ``n_steps`` random
    actions, in alternating chunks.

    Each chunk of env steps is replayed raw at once, from the state it started in, so that a
    change in the machine's load hits both alike; the env then goes on where it was.
    """
    backend = env.unwrapped.backend
    env.reset(seed=int(rng.integers(1 << 30)))
    t_env = t_raw = 0.0
    lengths, length = [], 0
    for first in range(0, n_steps, chunk):
        actions = rng.integers(0, 49, size=min(chunk, n_steps - first))
        start_state = full_state(backend)
        dt, trace = env_chunk(env, actions)
        end_state = full_state(backend)
        t_env += dt
        t_raw += raw_replay(backend, trace, start_state)
        mujoco.mj_setState(
            backend.model, backend.data, end_state, mujoco.mjtState.mjSTATE_INTEGRATION
        )
        mujoco.mj_forward(backend.model, backend.data)
        for entry in trace:
            if entry[0] == "step":
                length += 1
            else:
                lengths.append(length)
                length = 0
    return t_env, t_raw, lengths


class FloorStep:
    """A step that applies the action and steps the physics, nothing else; episode ``k``
    ends after ``lengths[k]`` actions.

    Bare ``mj_step`` stands in for ``backend.advance()``, which does no more with the default
    sensors (no IMU clock, no pushes); the env's reading is left as the reset made it.
    """

    def __init__(self, env: gym.Env, lengths: list[int]) -> None:
        self.skill_env = env.unwrapped
        self.lengths = iter(lengths)
        self.left = next(self.lengths, -1)
        self.observation = np.zeros(12, dtype=np.int64)

    def __call__(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        env = self.skill_env
        env._apply(int(action))
        mujoco.mj_step(env.backend.model, env.backend.data, nstep=env.backend.substeps)
        self.left -= 1
        done = self.left == 0
        if done:
            self.left = next(self.lengths, -1)
        return self.observation.copy(), 0.0, done, False, {}


def floor_efficiency(
    env: gym.Env, n_steps: int, chunk: int, lengths: list[int], rng: np.random.Generator
) -> float:
    """Raw replay time over env time with :class:`FloorStep` as the env's step (``rng``: a
    copy of the full run's generator, so that the same actions and resets are played)."""
    env.unwrapped.step = FloorStep(env, lengths)
    try:
        t_env, t_raw, floor_lengths = env_and_raw(env, n_steps, chunk, rng)
    finally:
        del env.unwrapped.step  # the class's step again
    if floor_lengths != lengths:
        raise RuntimeError(
            f"the floor reset after {floor_lengths[:5]}... actions, not {lengths[:5]}"
        )
    return t_raw / t_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps per run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--chunk", type=int, default=50, help="env steps per side-by-side chunk")
    parser.add_argument("--skill", default="rotate_right")
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1 or args.chunk < 1:
        parser.error("--steps, --repeats and --chunk must be >= 1")
    env = gym.make("dexgrip/Skill-v0", skill=args.skill)
    substeps = env.unwrapped.backend.substeps
    rng = np.random.default_rng(0)
    ratios, floors, env_rates, raw_rates = [], [], [], []
    for _ in range(args.repeats):
        same_rng = copy.deepcopy(rng)
        t_env, t_raw, lengths = env_and_raw(env, args.steps, args.chunk, rng)
        ratios.append(t_raw / t_env)
        env_rates.append(args.steps / t_env)
        raw_rates.append(args.steps * substeps / t_raw)
        floors.append(floor_efficiency(env, args.steps, args.chunk, lengths, same_rng))
    raw, steps = statistics.median(raw_rates), statistics.median(env_rates)
    print(f"skill {args.skill}, {substeps} substeps/action, medians of {args.repeats} runs")
    print(f"raw mj_step/s           {raw:10.0f}  ({raw / substeps:.0f} action-equivalents/s)")
    print(f"env steps/s             {steps:10.1f}")
    print(f"efficiency              {statistics.median(ratios):10.3f}  (target >= 0.95)")
    print(f"floor                   {statistics.median(floors):10.3f}  (action and physics only)")
    factor = steps / REAL_GRIPPER_ACTIONS_PER_S
    print(f"actions/s vs real (2/s) {factor:10.0f}x  (target >= 100x; the paper's sim: 20x)")
    env.close()


if __name__ == "__main__":
    main()
