"""True success: the simulator's ground truth scored against the task's goal.

Evaluation reports it beside the success the sensors declare. It reads the backend's
ground-truth capability after an episode has ended; nothing that acts (observations, rewards,
terminations, option choices) ever reads it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dexgrip.rotations import quat_to_matrix

#: Largest distance (m) of the ball's centre from the gripper's axis (the world z axis in both
#: scenes) for a ball without a finger contact at that instant to count as in the hand.
IN_HAND_DISTANCE = 0.02


def true_success(env: Any) -> bool | None:
    """Whether the ball of an orientation env is truly held with the target in the goal.

    The goal is the task's tolerances (``top_tolerance``, ``heading_tolerance``) without the
    sensors' margin. None when the env has no backend with ground truth (the real gripper, or
    a test env without a gripper).
    """
    base = env.unwrapped
    backend = getattr(base, "backend", None)
    observer = getattr(base, "observer", None)
    if observer is None or backend is None or not getattr(backend, "supports_ground_truth", False):
        return None
    truth = backend.ground_truth()
    # in the hand: on neither the seat nor the floor, and touched by the fingers or over the
    # gripper's axis (a ball rattling in the grasp has no contact at some instants)
    centred = float(np.linalg.norm(truth.ball_position[:2])) < IN_HAND_DISTANCE
    held = not truth.touching_floor and (truth.finger_contacts >= 1 or centred)
    elevation, _, heading_error = observer.angles(quat_to_matrix(truth.ball_quat))
    return held and observer.within_tolerances(elevation, heading_error)
