"""The machine-speed probe times the same physics every time."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexgrip.backends.mujoco_backend import MujocoBackend
from dexgrip.training import machine_speed
from dexgrip.training.machine_speed import physics_speed


def test_probe_reports_the_median_rate_of_steps_per_second(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ticks = iter([0.0, 0.5, 10.0, 10.25, 20.0, 21.0])  # repeats of 0.5 s, 0.25 s and 1 s
    monkeypatch.setattr(machine_speed, "perf_counter", lambda: next(ticks))
    assert physics_speed(steps=100, repeats=3) == pytest.approx(200.0)  # of 200, 400 and 100


def test_probe_steps_the_same_physics_from_the_grasp_keyframe(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls: list[tuple[np.ndarray, np.ndarray, int]] = []
    real_step = mujoco.mj_step

    def step(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        before = d.qpos.copy()
        real_step(m, d, nstep=nstep)
        calls.append((before, d.qpos.copy(), nstep))

    monkeypatch.setattr(machine_speed.mujoco, "mj_step", step)
    physics_speed(steps=50, repeats=3)
    assert [n for _, _, n in calls] == [50, 50, 50]
    backend = MujocoBackend()
    backend.reset("grasp")
    grasp = backend.data.qpos.copy()
    backend.close()
    for before, after, _ in calls:
        np.testing.assert_array_equal(before, grasp)
        np.testing.assert_array_equal(after, calls[0][1])


@pytest.mark.parametrize(("kwargs", "bad"), [({"steps": 0}, "steps=0"), ({"repeats": 1.5}, "1.5")])
def test_probe_refuses_bad_counts(kwargs: dict, bad: str) -> None:
    with pytest.raises(ValueError, match=bad):
        physics_speed(**kwargs)
