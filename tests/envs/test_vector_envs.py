"""``gym.make_vec`` on ``dexgrip/Skill-v0``: both modes step like single envs seeded alike."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.envs.scripted import HandCodedSkill

SKILL = "rotate_right"
STEPS = 8


def _single(seed: int, actions: list[int], **kwargs: object) -> dict[str, np.ndarray]:
    env = gym.make("dexgrip/Skill-v0", skill=SKILL, **kwargs)
    try:
        obs, info = env.reset(seed=seed)
        out = {"obs": [obs], "reward": [], "terminated": [], "height": [info["height"]]}
        for a in actions:
            obs, r, term, _, info = env.step(a)
            out["obs"].append(obs)
            out["reward"].append(r)
            out["terminated"].append(term)
            out["height"].append(info["height"])
    finally:
        env.close()
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_steps_like_single_envs(mode: str) -> None:
    gait = HandCodedSkill(SKILL)
    first = [gait.act() for _ in range(STEPS)]
    second = [int(a) for a in np.random.default_rng(3).integers(0, 49, STEPS)]
    kwargs = {"sensors": "realistic"}  # the noise, too, must follow the seeds
    envs = gym.make_vec(
        "dexgrip/Skill-v0", num_envs=2, vectorization_mode=mode, skill=SKILL, **kwargs
    )
    try:
        assert envs.single_action_space == gym.spaces.Discrete(49)
        obs, info = envs.reset(seed=[10, 11])
        got = {"obs": [obs], "reward": [], "terminated": [], "height": [info["height"]]}
        for a, b in zip(first, second, strict=True):
            obs, r, term, trunc, info = envs.step(np.array([a, b]))
            assert not trunc.any()
            got["obs"].append(obs)
            got["reward"].append(r)
            got["terminated"].append(term)
            got["height"].append(info["height"])
    finally:
        envs.close()
    for i, (seed, actions) in enumerate(((10, first), (11, second))):
        alone = _single(seed, actions, **kwargs)
        ends = np.flatnonzero(alone["terminated"])
        n = ends[0] + 1 if ends.size else STEPS  # a vector env resets after a termination
        for key, values in alone.items():
            column = np.asarray(got[key])[:, i]
            span = n + 1 if key in ("obs", "height") else n
            np.testing.assert_array_equal(column[:span], values[:span], err_msg=key)
    assert np.asarray(got["reward"])[:, 0].sum() > 0  # the gait turns its ball
