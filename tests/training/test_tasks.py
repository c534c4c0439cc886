"""High-level tasks seeded one by one: the same rows in one process or in a pool."""

from __future__ import annotations

import json

import numpy as np
import pytest

import dexgrip
from dexgrip.agents import SarsaLambda
from dexgrip.hierarchy import Option, OptionSet
from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, SKILL_OBSERVATION_SPACE
from dexgrip.hierarchy.rule import ExploringRulePolicy
from dexgrip.training.tasks import (
    MAX_CHUNK,
    TaskSeries,
    chunk_size,
    run_series,
    run_tasks,
    task_pool,
)


def _series(seed: int = 5, **env_kwargs: object) -> TaskSeries:
    """The exploring rule over the gaits, but an untrained twist that breaks every tie with
    its generator: each task draws from two reseeded streams."""
    agent = SarsaLambda(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
    )
    options = list(OptionSet.hand_coded())
    k = dexgrip.SKILLS.index("rotate_right")
    options[k] = Option("rotate_right", agent, max_steps=4)
    return TaskSeries(OptionSet(options), ExploringRulePolicy(0.5, 0), seed, env_kwargs)


def _same(a: object, b: object) -> None:
    assert a.episodes.rows() == b.episodes.rows()  # type: ignore[attr-defined]
    for name in ("runs", "drops", "actions"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.physics == b.physics  # type: ignore[attr-defined]


def test_a_series_gives_the_same_rows_in_a_pool_and_in_chunks() -> None:
    series = _series()
    alone = run_series(series, 0, 6)
    k = dexgrip.SKILLS.index("rotate_right")
    assert alone.runs[:, k].sum() > 0  # the twist ran, so its ties drew numbers
    assert np.array_equal(alone.actions.sum(axis=1), alone.episodes.low_level_actions)
    with task_pool(2) as pool:
        _same(run_series(series, 0, 6, pool=pool, chunk=2), alone)
    _same(run_series(series, 0, 6, chunk=4), alone)
    middle = run_series(series, 2, 3)  # a task is the same wherever a series begins
    assert middle.episodes.rows() == alone.episodes.rows()[2:5]
    assert np.array_equal(middle.actions, alone.actions[2:5])
    assert len(run_series(series, 3, 0)) == 0


def test_tasks_leave_the_series_policies_as_they_were() -> None:
    series = _series()
    before = series.policy.rng.bit_generator.state
    k = dexgrip.SKILLS.index("rotate_right")
    twist = series.options[k].policy.rng.bit_generator.state
    first = run_tasks(series, 0, 2)
    assert series.policy.rng.bit_generator.state == before
    assert series.options[k].policy.rng.bit_generator.state == twist
    _same(run_tasks(series, 0, 2), first)  # and so a second run is the first


def test_another_seed_gives_other_tasks() -> None:
    assert (
        run_tasks(_series(5), 0, 3).episodes.rows() != run_tasks(_series(6), 0, 3).episodes.rows()
    )


def test_randomised_tasks_record_their_gripper() -> None:
    nominal = run_tasks(_series(), 0, 2)
    randomised = run_tasks(_series(randomize=True), 0, 2)
    assert nominal.physics == (None, None)
    drawn = [json.loads(p) for p in randomised.physics]  # type: ignore[arg-type]
    assert drawn[0] != drawn[1] and all(isinstance(d, dict) and d for d in drawn)


def test_a_randomised_gripper_starts_from_the_nominal_orientation() -> None:
    """The orientation is drawn before the gripper: task k of the randomised evaluation
    begins where task k of the nominal one does."""
    import gymnasium as gym

    quats = []
    for world in ({}, {"randomize": True}):
        env = gym.make("dexgrip/Orient-v0", **world)
        backend = env.unwrapped.backend
        reset = backend.reset

        def spy(*args: object, reset: object = reset, **kwargs: object) -> object:
            quats.append(np.asarray(kwargs["ball_quat"]))
            return reset(*args, **kwargs)  # type: ignore[operator]

        backend.reset = spy
        env.reset(seed=123)
        env.close()
    assert len(quats) == 2 and np.array_equal(quats[0], quats[1])


def test_chunks_share_the_work_and_bad_arguments_are_refused() -> None:
    assert chunk_size(120, 2) == 15 and chunk_size(1000, 2) == MAX_CHUNK
    assert chunk_size(3, 2) == 1 and chunk_size(0, 1) == 1
    series = _series()
    with pytest.raises(ValueError, match="seed=-1 must be an integer >= 0"):
        TaskSeries(series.options, series.policy, -1)
    with pytest.raises(ValueError, match="count=-2 must be >= 0"):
        run_series(series, 0, -2)
    with pytest.raises(ValueError, match="first=-1"):
        run_tasks(series, -1, 2)
    with pytest.raises(ValueError, match="chunk=0 must be >= 1"):
        run_series(series, 0, 2, chunk=0)
    with pytest.raises(ValueError, match="workers=0 must be >= 1"), task_pool(0):
        pass
