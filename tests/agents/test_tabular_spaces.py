"""Space handling: flat state index of Discrete / MultiDiscrete observations, descriptions."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from dexgrip.agents.spaces import (
    StateIndexer,
    check_action_space,
    space_from_dict,
    space_to_dict,
)


def test_discrete_with_start() -> None:
    idx = StateIndexer(spaces.Discrete(5, start=-2))
    assert idx.n_states == 5
    assert [idx(o) for o in (-2, 0, 2)] == [0, 2, 4]
    assert idx(np.int64(1)) == 3
    assert idx.observation(4) == 2
    with pytest.raises(ValueError, match="outside"):
        idx(3)


def test_multidiscrete_matches_ravel_multi_index() -> None:
    space = spaces.MultiDiscrete([5] * 12)
    idx = StateIndexer(space)
    assert idx.n_states == 5**12
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs = space.sample()
        assert idx(obs) == np.ravel_multi_index(tuple(obs), space.nvec)
        np.testing.assert_array_equal(idx.observation(idx(obs)), obs)
    assert idx(np.zeros(12, dtype=np.int64)) == 0
    assert idx(np.full(12, 4)) == 5**12 - 1
    assert isinstance(idx(rng.integers(0, 5, 12)), int)


def test_multidiscrete_2d_and_start() -> None:
    space = spaces.MultiDiscrete(np.array([[2, 3], [4, 5]]), start=np.array([[1, 0], [0, -1]]))
    idx = StateIndexer(space)
    assert idx.n_states == 120
    seen = {idx(space.sample()) for _ in range(2000)}
    assert min(seen) >= 0 and max(seen) < 120 and len(seen) > 100
    obs = np.array([[2, 2], [3, 3]])
    np.testing.assert_array_equal(idx.observation(idx(obs)), obs)


@pytest.mark.parametrize(
    "obs", [np.array([5, 0, 0]), np.array([-1, 0, 0]), np.array([0, 0]), np.array([0, 0, 0, 0])]
)
def test_multidiscrete_rejects_outside(obs: np.ndarray) -> None:
    idx = StateIndexer(spaces.MultiDiscrete([5, 5, 5]))
    with pytest.raises(ValueError, match="outside"):
        idx(obs)


@pytest.mark.parametrize(
    ("space", "obs"),
    [
        (spaces.Discrete(5), 3.7),
        (spaces.Discrete(5), float("nan")),
        (spaces.MultiDiscrete([5, 5]), [1, float("nan")]),
        (spaces.MultiDiscrete([5, 5]), np.array([2.5, 1.0])),
        (spaces.MultiDiscrete([5, 5]), np.array([np.inf, 1.0])),
    ],
)
def test_nan_and_fractions_are_refused_not_truncated(space: spaces.Space, obs: object) -> None:
    with pytest.raises(ValueError, match="not whole numbers"):
        StateIndexer(space)(obs)


def test_whole_floats_index_like_integers() -> None:
    assert StateIndexer(spaces.Discrete(5))(3.0) == 3
    multi = StateIndexer(spaces.MultiDiscrete([5, 5]))
    assert multi(np.array([2.0, 1.0])) == multi(np.array([2, 1])) == 11


@pytest.mark.parametrize(
    "space",
    [spaces.Box(0, 1, (2,)), spaces.Dict({"a": spaces.Discrete(2)}), spaces.MultiBinary(3)],
)
def test_unsupported_observation_spaces(space: spaces.Space) -> None:
    with pytest.raises(TypeError, match="Discrete or MultiDiscrete"):
        StateIndexer(space)


def test_action_space_must_be_discrete() -> None:
    assert check_action_space(spaces.Discrete(49)) == 49
    with pytest.raises(TypeError, match="Discrete action"):
        check_action_space(spaces.MultiDiscrete([7, 7]))


@pytest.mark.parametrize(
    "space",
    [
        spaces.Discrete(7, start=1),
        spaces.MultiDiscrete([5] * 12),
        spaces.MultiDiscrete(np.array([[2, 3], [4, 5]])),
        spaces.Box(-1.0, 1.0, (3,)),
        spaces.Box(np.float32([0.0, -np.inf]), np.float32([1.0, np.inf])),
    ],
)
def test_space_description_round_trip(space: spaces.Space) -> None:
    again = space_from_dict(space_to_dict(space))
    assert again == space
