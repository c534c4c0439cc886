"""True success: the simulator's ground truth scored against the task's goal.

Evaluation reports it beside the success the sensors declare. It reads the backend's
ground-truth capability after an episode has ended; nothing that acts (observations, rewards,
terminations, option choices) ever reads it.
"""

from __future__ import annotations

from typing import Any

from dexgrip.rotations import quat_to_matrix


def true_success(env: Any) -> bool | None:
    """Whether the ball of an orientation env is truly held with the target in the goal.

    The goal is the task's tolerances (``top_tolerance``, ``heading_tolerance``) without the
    sensors' margin. None when the env has no backend with ground truth (the real gripper, or
    a test env without a gripper).
    """
    base = env.unwrapped
    backend = getattr(base, "backend", None)
    observer = getattr(base, "observer", None)
    if observer is None or not getattr(backend, "supports_ground_truth", False):
        return None
    truth = backend.ground_truth()
    # in the hand: touched by a tip, on neither the seat nor the floor (a tip alone can carry
    # it while the links touch it too)
    held = truth.tip_contacts >= 1 and not truth.touching_floor
    elevation, _, heading_error = observer.angles(quat_to_matrix(truth.ball_quat))
    return held and observer.within_tolerances(elevation, heading_error)
