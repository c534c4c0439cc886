"""Minari datasets: a recording round-trips, values equal, and replays on a fresh env."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import dexgrip  # noqa: F401  (registers the envs)

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

from dexgrip.training.datasets import DatasetError, flatten, open_dataset  # noqa: E402
from dexgrip.training.recording import (  # noqa: E402
    GaitPolicy,
    RandomActions,
    RulePolicy,
    record,
    step_info,
)


@pytest.fixture(autouse=True)
def _root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "datasets"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


def _replay(dataset: Any, index: int) -> dict[str, Any]:
    """Episode ``index`` played again on the recovered env from its seed with its actions."""
    episode = dataset[index]
    (meta,) = dataset.storage.get_episode_metadata([index])
    env = dataset.recover_environment()
    try:
        obs, info = env.reset(seed=int(meta["seed"]))
        out: dict[str, list[Any]] = {"obs": [obs], "rewards": [], "terms": [], "infos": []}
        out["infos"].append(flatten(step_info(env, info)))
        for a in episode.actions:
            obs, r, term, _, info = env.step(int(a))
            out["obs"].append(obs)
            out["rewards"].append(r)
            out["terms"].append(term)
            out["infos"].append(flatten(step_info(env, info)))
    finally:
        env.close()
    return out


def test_gait_dataset_round_trips_and_replays() -> None:
    env = gym.make("dexgrip/Skill-v0", skill="rotate_x_pos", max_episode_steps=15)
    try:
        record("dexgrip/rotate_x_pos/gait-v0", env, GaitPolicy("rotate_x_pos"), 25, seed=3)
    finally:
        env.close()
    ds = minari.load_dataset("dexgrip/rotate_x_pos/gait-v0")
    assert (ds.total_episodes, ds.total_steps) == (2, 25)
    assert ds.observation_space == gym.spaces.MultiDiscrete([5] * 12)
    assert ds.action_space == gym.spaces.Discrete(49)
    last = ds[1]
    assert len(last) == 10 and last.truncations[-1] and not last.terminations.any()  # budget
    for i in range(2):
        ep, again = ds[i], _replay(ds, i)
        np.testing.assert_array_equal(ep.observations, np.stack(again["obs"]))
        np.testing.assert_array_equal(ep.rewards, again["rewards"])
        np.testing.assert_array_equal(ep.terminations, again["terms"])
        gait = GaitPolicy("rotate_x_pos")
        gait.reset()
        assert list(ep.actions) == [gait.act(None, {}) for _ in ep.actions]
        for key in ("sensors/actor_positions", "sensors/ball_quat", "truth/ball_position"):
            group, name = key.split("/")
            np.testing.assert_array_equal(
                ep.infos[group][name], np.stack([s[key] for s in again["infos"]])
            )
        np.testing.assert_array_equal(ep.infos["levels"], [s["levels"] for s in again["infos"]])
        progress = ep.infos["reward_terms"]["progress"]
        assert np.isnan(progress[0])  # no reward at the reset
        terms = ep.infos["reward_terms"]
        total = terms["below_gamma"][1:] + terms["lifted"][1:] + terms["progress"][1:]
        np.testing.assert_allclose(total, ep.rewards, rtol=0, atol=1e-12)
    meta = list(ds.storage.get_episode_metadata([0, 1]))
    assert [m["skill"] for m in meta] == ["rotate_x_pos"] * 2
    assert [m["policy"] for m in meta] == ["gait"] * 2 and meta[0]["sensors"] == "ideal"
    assert meta[0]["seed"] != meta[1]["seed"]
    np.testing.assert_allclose(meta[0]["return"], ds[0].rewards.sum())
    info = ds.storage.metadata["dexgrip"]
    assert info["env_kwargs"] == {"skill": "rotate_x_pos"} and info["randomize"] is None


def test_realistic_randomised_episodes_keep_their_settings() -> None:
    env = gym.make("dexgrip/Skill-v0", skill="lower", sensors="realistic", randomize=True)
    try:
        record("dexgrip/lower/random-v0", env, RandomActions(49, seed=5), 12, seed=8)
    finally:
        env.close()
    ds = open_dataset("dexgrip/lower/random-v0")
    (meta,) = ds.storage.get_episode_metadata([0])
    assert meta["sensors"] == "realistic" and meta["randomized"]
    ranges = ds.storage.metadata["dexgrip"]["randomize"]
    low, high = ranges["tip_friction"]
    assert low <= meta["physics"]["tip_friction"] <= high
    assert ds.storage.metadata["dexgrip"]["sensor_profile"]["ir_noise"] > 0
    ep = ds[0]
    noise = ep.infos["sensors"]["actor_positions"] - ep.infos["sensors"]["actor_targets"]
    assert np.isfinite(noise).all()
    # the IMU reading is not the true orientation, and the replay from the seed is exact
    assert not np.allclose(ep.infos["sensors"]["ball_quat"], ep.infos["truth"]["ball_quat"])
    again = _replay(ds, 0)
    np.testing.assert_array_equal(ep.rewards, again["rewards"])
    np.testing.assert_array_equal(
        ep.infos["sensors"]["ball_height"], [s["sensors/ball_height"] for s in again["infos"]]
    )


def test_orientation_task_dataset() -> None:
    env = gym.make("dexgrip/Orient-v0", start="grasp")
    try:
        record("dexgrip/orient/rule-v0", env, RulePolicy(), 4, seed=2)
    finally:
        env.close()
    ds = minari.load_dataset("dexgrip/orient/rule-v0")
    ep = ds[0]
    assert ds.observation_space == gym.spaces.Discrete(33) and ep.observations.shape == (5,)
    assert ep.infos["action_mask"].shape == (5, 8)
    assert ep.infos["sensors"]["actor_positions"].shape == (5, 12)
    assert all(isinstance(s, bytes | str) for s in ep.infos["high_level_state"])
    again = _replay(ds, 0)
    np.testing.assert_array_equal(ep.observations, again["obs"])
    np.testing.assert_array_equal(ep.rewards, again["rewards"])


def test_existing_dataset_and_interrupted_recording(_root: Path) -> None:
    env = gym.make("dexgrip/Skill-v0", skill="lift")
    try:
        record("dexgrip/lift/gait-v0", env, GaitPolicy("lift"), 3, seed=0)
        with pytest.raises(DatasetError, match="exists .*--force"):
            record("dexgrip/lift/gait-v0", env, GaitPolicy("lift"), 3, seed=0)

        class Broken(GaitPolicy):
            def act(self, obs: Any, info: Any) -> int:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            record("dexgrip/lift/broken-v0", env, Broken("lift"), 3, seed=0)
    finally:
        env.close()
    folder = _root / "dexgrip" / "lift"
    assert sorted(p.name for p in folder.iterdir()) == ["gait-v0", "namespace_metadata.json"]
    for missing in ("dexgrip/lift/broken-v0", "not a folder", str(folder)):
        with pytest.raises(DatasetError, match="no Minari dataset"):
            open_dataset(missing)
    assert open_dataset(folder / "gait-v0").total_steps == 3  # a folder works as well as the id


def test_infos_store_each_value_once_as_structured_arrays(_root: Path) -> None:
    """The reading and the ground truth are one structured array each, the env's entries that
    repeat the reading are left out, and both readers give the same columns."""
    import dataclasses

    import h5py

    from dexgrip.backends import GripperState
    from dexgrip.training.datasets import info_column
    from dexgrip.training.recording import READING_ALIASES

    env = gym.make("dexgrip/Skill-v0", skill="lower")
    try:
        record("dexgrip/lower/gait-v0", env, GaitPolicy("lower"), 12, seed=4)
        obs, info = env.reset(seed=4)
        first, gait = dict(info), GaitPolicy("lower")
        for _ in range(4):  # the aliases are what the env repeats, at every step
            reading = env.unwrapped.reading
            for key, field in READING_ALIASES.items():
                np.testing.assert_array_equal(info[key], getattr(reading, field))
            obs, *_, info = env.step(gait.act(obs, info))
    finally:
        env.close()
    ds = open_dataset("dexgrip/lower/gait-v0")
    with h5py.File(Path(ds.storage.data_path) / "main_data.hdf5", "r") as f:
        infos = f["episode_0/infos"]
        assert set(infos) == {
            "angle_change", "dropped", "touching_bottom", "levels", "lift",
            "reward_terms", "sensors", "truth",
        }  # fmt: skip
        assert all(isinstance(infos[k], h5py.Dataset) for k in ("sensors", "truth"))
        assert f["episode_0/observations"].chunks is None  # contiguous
    ep = ds[0]
    sensors = ep.infos["sensors"]
    assert sensors.dtype.names == tuple(f.name for f in dataclasses.fields(GripperState))
    assert sensors["actor_positions"].shape == (len(ep) + 1, 12)
    np.testing.assert_array_equal(sensors["ball_height"][0], first["height"])  # same seed
    # info_column reads a structured array and a dict (layout 1, other writers) alike
    as_dict = {"sensors": {n: sensors[n] for n in sensors.dtype.names}}
    for infos_ in (ep.infos, as_dict):
        np.testing.assert_array_equal(info_column(infos_, "sensors", "gyro"), sensors["gyro"])
        assert info_column(infos_, "sensors", "nothing") is None
    assert info_column(ep.infos, "absent", "gyro") is None


def test_minari_reads_a_dataset_back_into_its_own_writer(_root: Path) -> None:
    """A recorded dataset goes through Minari's own tools: combined with another recording
    (Minari's writer copies the episodes), the episodes and their infos are unchanged."""
    env = gym.make("dexgrip/Skill-v0", skill="lift")
    try:
        record("dexgrip/lift/a-v0", env, GaitPolicy("lift"), 6, seed=1)
        record("dexgrip/lift/b-v0", env, RandomActions(49, seed=2), 4, seed=2)
    finally:
        env.close()
    a, b = minari.load_dataset("dexgrip/lift/a-v0"), minari.load_dataset("dexgrip/lift/b-v0")
    both = minari.combine_datasets([a, b], "dexgrip/lift/both-v0")
    assert (both.total_episodes, both.total_steps) == (2, 10)
    for original, copy in ((a[0], both[0]), (b[0], both[1])):
        np.testing.assert_array_equal(copy.actions, original.actions)
        np.testing.assert_array_equal(copy.rewards, original.rewards)
        for group in ("sensors", "truth", "reward_terms"):
            assert copy.infos[group].dtype == original.infos[group].dtype
            for name in original.infos[group].dtype.names:  # field by field: NaN == NaN
                np.testing.assert_array_equal(copy.infos[group][name], original.infos[group][name])
        np.testing.assert_array_equal(copy.infos["levels"], original.infos["levels"])


def test_only_flat_spaces_are_written() -> None:
    from dexgrip.training.datasets import write_dataset

    class DictEnv:
        observation_space = gym.spaces.Dict({"a": gym.spaces.Discrete(2)})
        action_space = gym.spaces.Discrete(2)

    with pytest.raises(DatasetError, match="observation space Dict.* not a flat array space"):
        write_dataset("dexgrip/x/dict-v0", [], env=DictEnv(), metadata={}, description="")
