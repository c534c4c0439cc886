"""Agent files: round trips, atomic writes, clear errors for bad files."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from dexgrip import __version__
from dexgrip.agents import (
    AgentFileError,
    ExponentialDecay,
    FormatVersionError,
    Linear,
    QLambda,
    QLearning,
    Sarsa,
    SarsaLambda,
    SpaceMismatchError,
    load_agent,
    persistence,
)
from dexgrip.training import train

ALL = (QLearning, Sarsa, QLambda, SarsaLambda)
VISIT_ARRAYS = ("visit_states", "visit_actions", "visit_counts")


def trained(cls: type, env: gym.Env, episodes: int = 40, **extra: Any) -> Any:
    kw: dict[str, Any] = {
        "alpha": Linear(0.5, 0.1, 30),
        "gamma": 0.95,
        "epsilon": ExponentialDecay(0.5, 0.95, 0.05),
        "seed": 3,
        **extra,
    }
    if cls in (QLambda, SarsaLambda):
        kw.update(lam=0.7, trace="replacing")
    agent = cls(env.observation_space, env.action_space, **kw)
    train(env, agent, episodes, seed=0)
    return agent


@pytest.mark.parametrize("table", ["sparse", "dense"])
@pytest.mark.parametrize("cls", ALL)
def test_round_trip_same_greedy_actions_and_continuation(
    cls: type, table: str, tmp_path: Path
) -> None:
    env = gym.make("FrozenLake-v1")
    agent = trained(cls, env, table=table)
    path = agent.save(tmp_path / "agent.npz")
    loaded = cls.load(path, observation_space=env.observation_space, action_space=env.action_space)
    assert type(loaded) is cls and loaded.table.kind == table
    assert loaded.hyperparameters() == agent.hyperparameters()
    assert loaded.episodes == agent.episodes == 40
    for s in range(16):
        np.testing.assert_array_equal(loaded.q_values(s), agent.q_values(s))
    # identical greedy actions, ties included (the RNG state travels with the file)
    assert [loaded.act(s, greedy=True) for s in range(16)] == [
        agent.act(s, greedy=True) for s in range(16)
    ]
    # and training goes on identically
    r1 = train(env, agent, 20, seed=9).returns
    r2 = train(env, loaded, 20, seed=9).returns
    np.testing.assert_array_equal(r1, r2)
    for s in range(16):
        np.testing.assert_array_equal(loaded.q_values(s), agent.q_values(s))


def test_load_agent_dispatches_on_algorithm(tmp_path: Path) -> None:
    env = gym.make("FrozenLake-v1")
    path = trained(SarsaLambda, env).save(tmp_path / "a.npz")
    agent = load_agent(path)
    assert isinstance(agent, SarsaLambda) and agent.lam == 0.7 and agent.trace == "replacing"


def test_large_space_round_trip(tmp_path: Path) -> None:
    obs_space, act_space = spaces.MultiDiscrete([5] * 12), spaces.Discrete(49)
    agent = QLearning(obs_space, act_space, alpha=0.5, gamma=0.9, epsilon=0.3, seed=1)
    obs_space.seed(1)
    observations = [obs_space.sample() for _ in range(300)]
    agent.start(observations[0])
    for o in observations[1:]:
        agent.step(float(o[0]), o, False, False)
    agent.step(0.0, observations[0], True, False)
    path = agent.save(tmp_path / "big.npz")
    assert path.stat().st_size < 300 * 49 * 4 + 50_000
    loaded = QLearning.load(path)
    assert loaded.table.kind == "sparse" and loaded.table.n_rows == agent.table.n_rows
    for o in observations:
        assert loaded.act(o, greedy=True) == agent.act(o, greedy=True)


def test_save_inside_episode_refused(tmp_path: Path) -> None:
    agent = Sarsa(spaces.Discrete(3), spaces.Discrete(2), alpha=0.1, gamma=0.9, epsilon=0.1)
    agent.start(0)
    with pytest.raises(RuntimeError, match="episode"):
        agent.save(tmp_path / "a.npz")


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    env = gym.make("FrozenLake-v1")
    return trained(QLambda, env).save(tmp_path / "agent.npz")


def test_file_layout_has_metadata_and_no_pickles(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as data:
        assert set(data.files) == {"__metadata__", "states", "q", *VISIT_ARRAYS}
        meta = json.loads(data["__metadata__"].tobytes())
    assert meta["format"] == "dexgrip.agent"
    assert meta["format_version"] == persistence.FORMAT_VERSION
    assert meta["algorithm"] == "QLambda"
    assert meta["dexgrip_version"] == __version__
    assert meta["observation_space"] == {"type": "Discrete", "n": 16, "start": 0}
    assert meta["hyperparameters"]["alpha"] == {
        "schedule": {"type": "Linear", "start": 0.5, "end": 0.1, "steps": 30}
    }


def test_saving_an_agent_again_later_gives_the_same_bytes(
    saved: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import time

    agent = QLambda.load(saved)
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 86400.0)  # a day later
    again = agent.save(saved.with_name("again.npz"))
    assert again.read_bytes() == saved.read_bytes()


def test_atomic_write_leaves_no_temp_files_and_keeps_old_file(
    saved: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = saved.read_bytes()
    assert [p.name for p in saved.parent.iterdir()] == ["agent.npz"]

    def boom(*args: Any, **kwargs: Any) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(persistence.np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        persistence.write_agent_file(saved, {"q": np.zeros(2)}, {"algorithm": "X"})
    assert saved.read_bytes() == before
    assert [p.name for p in saved.parent.iterdir()] == ["agent.npz"]


@pytest.mark.parametrize("keep", [0.0, 0.1, 0.5, 0.9, 0.99])
def test_truncated_file(saved: Path, keep: float) -> None:
    data = saved.read_bytes()
    saved.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(AgentFileError, match=r"agent\.npz"):
        QLambda.load(saved)


def test_corrupt_bytes_inside_array(saved: Path) -> None:
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as zf:
        info = zf.getinfo("q.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 128  # past header
    data[start : start + 16] = bytes(16)
    data[start] ^= 0xFF
    saved.write_bytes(bytes(data))
    with pytest.raises(AgentFileError, match="corrupt"):
        QLambda.load(saved)


def test_not_an_agent_file(tmp_path: Path) -> None:
    plain = tmp_path / "plain.npz"
    np.savez(plain, q=np.zeros(3))
    with pytest.raises(AgentFileError, match="not a dexgrip agent file"):
        load_agent(plain)
    text = tmp_path / "text.npz"
    text.write_text("hello")
    with pytest.raises(AgentFileError, match=r"text\.npz.*not an \.npz archive") as err:
        load_agent(text)
    assert "allow_pickle" not in str(err.value)  # never advise loading pickles
    npy = tmp_path / "single.npz"
    with npy.open("wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(AgentFileError, match="single"):
        load_agent(npy)
    with pytest.raises(AgentFileError, match="no such"):
        load_agent(tmp_path / "missing.npz")


def test_pickled_arrays_are_never_loaded(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    meta = np.frombuffer(json.dumps({"format": "dexgrip.agent"}).encode(), dtype=np.uint8)
    np.savez(path, __metadata__=meta, q=np.array([{"x": 1}], dtype=object))
    with pytest.raises(AgentFileError, match="never loads") as err:
        load_agent(path)
    assert "allow_pickle" not in str(err.value)
    with pytest.raises(TypeError, match="object"):
        persistence.write_agent_file(path, {"q": np.array([None])}, {"algorithm": "X"})


def _rewrite_meta(path: Path, **changes: Any) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays.pop("__metadata__").tobytes())
    meta.update(changes)
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, __metadata__=blob, **arrays)


def test_other_format_version_names_both(saved: Path) -> None:
    _rewrite_meta(saved, format_version=99)
    with pytest.raises(FormatVersionError) as info:
        QLambda.load(saved)
    msg = str(info.value)
    assert "99" in msg and f"format version {persistence.FORMAT_VERSION}" in msg


def test_mismatched_spaces(saved: Path) -> None:
    with pytest.raises(SpaceMismatchError, match="observation_space"):
        QLambda.load(saved, observation_space=spaces.Discrete(64))
    with pytest.raises(SpaceMismatchError, match="action_space"):
        load_agent(saved, action_space=spaces.Discrete(5))


def test_wrong_algorithm(saved: Path) -> None:
    with pytest.raises(AgentFileError, match="QLambda agent, not a Sarsa"):
        Sarsa.load(saved)


def test_inconsistent_arrays(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["q"] = arrays["q"][:, :2].copy()
    np.savez(saved, **arrays)
    with pytest.raises(AgentFileError, match="inconsistent"):
        QLambda.load(saved)


def test_corrupt_metadata_json(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["__metadata__"] = np.frombuffer(b"{not json", dtype=np.uint8)
    np.savez(saved, **arrays)
    with pytest.raises(AgentFileError, match="metadata"):
        QLambda.load(saved)


@pytest.mark.parametrize(
    "key", ["hyperparameters", "observation_space", "action_space", "state", "algorithm"]
)
@pytest.mark.parametrize("bad", [[], "text", 3, None])
def test_metadata_of_the_wrong_json_type_names_the_file(saved: Path, key: str, bad: Any) -> None:
    if key == "algorithm" and isinstance(bad, str):
        bad = ["QLambda"]
    _rewrite_meta(saved, **{key: bad})
    for load in (load_agent, QLambda.load):
        with pytest.raises(AgentFileError, match=rf"agent\.npz: corrupt metadata: '{key}'"):
            load(saved)


def test_metadata_that_is_not_an_object_names_the_file(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for meta in ([1, 2], "dexgrip.agent"):
        arrays["__metadata__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        np.savez(saved, **arrays)
        with pytest.raises(AgentFileError, match=r"agent\.npz: .*not an object"):
            load_agent(saved)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", ["all", "one"])
def test_a_q_table_with_nan_or_inf_is_refused_at_load(
    saved: Path, value: float, where: str
) -> None:
    with np.load(saved, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    q = arrays["q"]
    if where == "all":
        q[...] = value
    else:
        q.flat[q.size // 2] = value
    np.savez(saved, **arrays)
    n = q.size if where == "all" else 1
    with pytest.raises(AgentFileError, match=rf"agent\.npz: array 'q' holds {n} of {q.size} "):
        load_agent(saved)


def test_load_agent_in_a_fresh_process(saved: Path) -> None:
    import subprocess
    import sys

    code = (
        "import sys; from dexgrip.agents.base import load_agent\n"
        f"a = load_agent({str(saved)!r}); print(type(a).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "QLambda"


@pytest.mark.parametrize("table", ["sparse", "dense"])
@pytest.mark.parametrize("cls", ALL)
def test_visit_counts_are_the_steps_taken_and_survive_a_round_trip(
    cls: type, table: str, tmp_path: Path
) -> None:
    env = gym.make("FrozenLake-v1")
    agent = trained(cls, env, table=table)
    counts = np.stack([agent.visits(s) for s in range(16)])
    assert counts.dtype == np.int64 and counts.min() >= 0
    assert counts.sum() == agent.total_steps  # one visit per learning step, no more
    terminal = [5, 7, 11, 12, 15]  # holes and goal: no action is ever taken there
    assert counts[terminal].sum() == 0
    loaded = cls.load(
        agent.save(tmp_path / "agent.npz"),
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    np.testing.assert_array_equal(np.stack([loaded.visits(s) for s in range(16)]), counts)


def test_a_file_saved_before_visit_counts_loads_with_none(saved: Path, tmp_path: Path) -> None:
    arrays, meta = persistence.read_agent_file(saved)
    old = persistence.write_agent_file(
        tmp_path / "old.npz", {k: arrays[k] for k in ("states", "q")}, meta
    )
    env = gym.make("FrozenLake-v1")
    agent = load_agent(old, observation_space=env.observation_space)
    assert agent.visit_table.n_rows == 0 and agent.visits(0).sum() == 0
    assert agent.q_values(0).shape == (4,)


def test_visit_counts_naming_a_pair_twice_are_refused(saved: Path, tmp_path: Path) -> None:
    arrays, meta = persistence.read_agent_file(saved)
    for name in ("visit_states", "visit_actions", "visit_counts"):
        arrays[name] = np.concatenate([arrays[name], arrays[name][:1]])
    bad = persistence.write_agent_file(tmp_path / "bad.npz", arrays, meta)
    with pytest.raises(AgentFileError, match="twice"):
        load_agent(bad)


def test_a_refused_reward_counts_no_visit() -> None:
    agent = QLearning(spaces.Discrete(3), spaces.Discrete(2), alpha=0.1, gamma=0.9, epsilon=0.1)
    agent.start(0)
    with pytest.raises(ValueError, match="not finite"):
        agent.step(float("nan"), 1, False, False)
    assert agent.visits(0).sum() == 0
    agent.step(1.0, 1, False, False)
    assert agent.visits(0).sum() == 1


def test_visit_counts_below_one_are_refused(saved: Path, tmp_path: Path) -> None:
    arrays, meta = persistence.read_agent_file(saved)
    arrays["visit_counts"] = -arrays["visit_counts"]
    bad = persistence.write_agent_file(tmp_path / "bad.npz", arrays, meta)
    with pytest.raises(AgentFileError, match=">= 1"):
        load_agent(bad)
