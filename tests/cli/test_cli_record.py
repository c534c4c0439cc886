"""``dexgrip record``: datasets from every kind of policy, and one-line errors for bad input."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from dexgrip.cli.main import main

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")


@pytest.fixture
def root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The Minari root ``--datasets-dir`` points at (also set for loading)."""
    folder = tmp_path / "datasets"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(folder))
    return folder


def _skill_agent(path: Path) -> Path:
    from dexgrip.agents import QLearning
    from dexgrip.envs import SkillEnv

    env = SkillEnv("rotate_left")
    space = env.observation_space
    agent = QLearning(space, env.action_space, alpha=0.1, gamma=0.9, epsilon=0.1, seed=0)
    env.close()
    agent.save(path)
    return path


def test_records_a_gait_a_skill_agent_and_a_high_level_agent(
    tmp_path: Path, root: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from dexgrip.agents import QLearning
    from dexgrip.hierarchy import OptionSet
    from dexgrip.hierarchy.orient_env import ORIENT_ACTION_SPACE, ORIENT_OBSERVATION_SPACE

    common = ["--datasets-dir", str(root), "--quiet"]
    assert main(["record", "--skill", "rotate_left", "--steps", "12", *common]) == 0
    assert "dataset dexgrip/rotate_left/gait-v0: 1 episodes, 12 actions" in capsys.readouterr().out
    agent = _skill_agent(tmp_path / "rl.npz")
    argv = ["record", "--skill", "rotate_left", "--agent", str(agent), "--steps", "5", *common]
    assert main(argv) == 0
    options = OptionSet.hand_coded().save(tmp_path / "options")
    high = QLearning(ORIENT_OBSERVATION_SPACE, ORIENT_ACTION_SPACE, alpha=0.1, gamma=1, epsilon=0)
    high.save(tmp_path / "hl.npz")
    argv = ["record", "--task", "--options", str(options), "--agent", str(tmp_path / "hl.npz"),
            "--steps", "2", "--seed", "4", *common]  # fmt: skip
    assert main(argv) == 0
    gait = minari.load_dataset("dexgrip/rotate_left/gait-v0")
    learned = minari.load_dataset("dexgrip/rotate_left/agent-v0")
    task = minari.load_dataset("dexgrip/orient/agent-v0")
    policy = learned.storage.metadata["dexgrip"]["policy"]
    assert policy == {"name": "agent", "agent": str(agent), "observation": "measured"}
    assert learned.total_steps == 5 and np.isin(learned[0].actions, np.arange(49)).all()
    assert len(gait[0]) == 12 and task.total_steps == 2
    assert task.storage.metadata["dexgrip"]["env_kwargs"]["options"] == str(options)
    assert np.isin(task[0].actions, np.arange(8)).all()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--skill", "lift", "--policy", "rule"], "unknown policy 'rule' for --skill lift"),
        (["--task", "--policy", "gait"], "unknown policy 'gait' for --task"),
        (["--skill", "lift", "--policy", "agent"], "--policy agent needs --agent FILE"),
        (["--task", "--policy", "agent"], "--policy agent needs --run RUN or --options"),
        (["--skill", "lift", "--agent", "missing.npz"], "agent file missing.npz not found"),
        (["--skill", "lift", "--run", "r"], "--run belongs to --task"),
        (["--skill", "lift", "--policy", "random", "--agent", "a.npz"], "plays no agent"),
        (["--skill", "lift", "--id", "no id"], "'no id' is not a Minari id"),
        (["--skill", "lyft"], "unknown skill 'lyft'"),
        (["--task", "--options", "nowhere"], "options manifest nowhere/manifest.json not found"),
        (["--task", "--obs-mode", "continuous"], "--obs-mode applies to --skill"),
    ],
)
def test_bad_input_is_one_line(
    argv: list[str], needle: str, root: Path, cli_error: Callable[[list[str]], str]
) -> None:
    assert needle in cli_error(["record", *argv, "--steps", "1", "--quiet"])
    assert not root.exists() or not any(root.rglob("metadata.json"))


def test_an_existing_dataset_needs_force(root: Path, cli_error: Callable[[list[str]], str]) -> None:
    argv = ["record", "--skill", "lift", "--steps", "2", "--quiet"]
    assert main(argv) == 0
    assert "exists" in cli_error(argv) and "--force" in cli_error(argv)
    assert main([*argv, "--steps", "3", "--force"]) == 0
    assert minari.load_dataset("dexgrip/lift/gait-v0").total_steps == 3
