"""How fast this machine runs the gripper's physics: a figure to set a run's wall time beside.

A shared machine's speed drifts within a day, so a wall time alone does not say whether a
change made a run faster. :func:`physics_speed` steps the nominal model from the ``grasp``
keyframe (the ball held by contact, the controls fixed) for a fixed number of steps, so that
every probe times the same physics; the pipeline probes before its first phase and after its
last (``summary.json``'s ``timing.physics_steps_per_second``; in a resumed run, before the
first phase of the segment that finished it).
"""

from __future__ import annotations

import statistics
from time import perf_counter

import mujoco

from dexgrip.backends.mujoco_backend import MujocoBackend

__all__ = ["PROBE_REPEATS", "PROBE_STEPS", "physics_speed"]

#: ``mj_step`` calls per timed repeat.
PROBE_STEPS = 10_000
#: Timed repeats; the probe reports their median.
PROBE_REPEATS = 3


def physics_speed(steps: int = PROBE_STEPS, repeats: int = PROBE_REPEATS) -> float:
    """Median ``mj_step`` calls per second of wall time over ``repeats`` runs of ``steps``
    steps of the nominal model, each from the ``grasp`` keyframe."""
    for name, value in (("steps", steps), ("repeats", repeats)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}={value!r} must be an integer >= 1")
    backend = MujocoBackend()
    rates = []
    try:
        for _ in range(repeats):
            backend.reset("grasp")
            start = perf_counter()
            mujoco.mj_step(backend.model, backend.data, nstep=steps)
            rates.append(steps / (perf_counter() - start))
    finally:
        backend.close()
    return statistics.median(rates)
