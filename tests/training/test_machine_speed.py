"""The machine-speed probe times the same physics every time."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexgrip.training import machine_speed
from dexgrip.training.machine_speed import physics_speed


def test_probe_reports_a_rate_of_steps_per_second(monkeypatch: pytest.MonkeyPatch) -> None:
    ticks = iter([0.0, 0.5, 10.0, 10.25, 20.0, 21.0])  # repeats of 0.5 s, 0.25 s and 1 s
    monkeypatch.setattr(machine_speed.time, "perf_counter", lambda: next(ticks))
    assert physics_speed(steps=100, repeats=3) == pytest.approx(200.0)  # the median of 200/400/100


def test_probe_steps_the_same_physics_each_repeat(monkeypatch: pytest.MonkeyPatch) -> None:
    ends: list[np.ndarray] = []
    real_step = mujoco.mj_step

    def step(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        real_step(m, d, nstep=nstep)
        ends.append(d.qpos.copy())

    monkeypatch.setattr(machine_speed.mujoco, "mj_step", step)
    physics_speed(steps=50, repeats=3)
    assert len(ends) == 3
    np.testing.assert_array_equal(ends[0], ends[1])
    np.testing.assert_array_equal(ends[0], ends[2])


@pytest.mark.parametrize(("kwargs", "bad"), [({"steps": 0}, "steps=0"), ({"repeats": 1.5}, "1.5")])
def test_probe_refuses_bad_counts(kwargs: dict, bad: str) -> None:
    with pytest.raises(ValueError, match=bad):
        physics_speed(**kwargs)
