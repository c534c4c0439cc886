"""Bad input: one line on stderr naming the problem and the fix, exit code 2, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from dexgrip.cli.main import main

HC = ["--skills", "hand-coded", "--episodes", "1", "--eval-episodes", "1", "--quiet"]


def test_subprocess_exit_code_and_one_line(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[orient]\nalpah = 0.3\n")
    res = subprocess.run(
        [sys.executable, "-m", "dexgrip.cli.main", "run", "--config", str(cfg), *HC],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert "unknown key 'orient.alpah'" in res.stderr and "alpha" in res.stderr


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[orient]\nalpah = 0.3\n", "unknown key 'orient.alpah'"),
        ("[runn]\nseed = 1\n", "unknown key 'runn'"),
        ("[orient]\nalpha = 2.0\n", "alpha=2.0"),
        ("[orient]\nepisodes = 'many'\n", "orient.episodes"),
        ("[run]\nskills = 'learnt'\n", "run.skills"),
        ("[skill]\nepisodes = -1\n", "episodes must be"),
        ("[skill.lift]\nalpah = 1\n", "skill.lift.alpah"),
        ("[skill]\nnot_a_skill = {episodes = 1}\n", "skill.not_a_skill"),
        ("[orient\n", "not valid TOML"),
    ],
)
def test_bad_config_files(
    tmp_path: Path, cli_error: Callable[[list[str]], str], toml: str, needle: str
) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    line = cli_error(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    assert needle in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "--config", "/nonexistent/c.toml"], "not found"),
        (["run", "--set", "orient.gamma=1.5"], "gamma"),
        (["run", "--set", "orient.q_init=inf"], "q_init=inf must be a finite number"),
        (["run", "--set", "orient.quadrant_margin=50"], "quadrant_margin=50 must be in [0, 45)"),
        (["run", "--set", "orient.bonus=-2"], "bonus=-2"),
        (["run", "--set", "alpha=0.1"], "TABLE.KEY=VALUE"),
        (["run", "--episodes", "-3"], "must be >= 0"),
        (["train-skill", "rotate_z"], "unknown skill 'rotate_z'"),
        (["train-orient"], "--options DIR or --hand-coded"),
        (["train-orient", "--options", "/nonexistent"], "not an options folder"),
        (["evaluate", "/nonexistent/run"], "not found"),
        (["evaluate", "--options", "/nonexistent"], "both --options DIR and --agent"),
        (["render", "--skill", "lift", "--out", "x.avi"], ".mp4 or .gif"),
        (["evaluate", "--skill", "lift", "--task-prob", "nan"], "not a probability in [0, 1]"),
        (["evaluate", "runs/x", "--task-prob", "0.5"], "give --skill SKILL"),
        (["plot", "/nonexistent"], "not found"),
        (["sweep"], "--skill NAME or --orient"),
        (["sweep", "--skill", "lift", "--grid", "alpah=0.1"], "skill.alpah"),
        (["sweep", "--orient", "--grid", "alpha"], "KEY=V1,V2"),
        (["hw", "check"], "--interface and --channel"),
        (["hw", "check", "--sim", "--interface", "socketcan"], "private virtual bus"),
        (["reproduce", "timing", "--run", "/nonexistent"], "summary.json"),
    ],
)
def test_bad_arguments(argv: list[str], needle: str, cli_error: Callable[[list[str]], str]) -> None:
    assert needle in cli_error(argv)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", "--set", "option.max_steps=-3"], "option.max_steps=-3: option lift: need"),
        (["run", "--set", "option.max_steps=5"], "gaits that qualification compares"),
        (["run", "--skills", "hand-coded", "--set", "option.max_steps=0"], "option.max_steps"),
        (
            ["run", "--set", "option.twist_initiation=sideways"],
            "option.twist_initiation='sideways': twist_initiation='sideways' is not one of",
        ),
        (["run", "--set", "option.initiation=held"], "replaced by 'option.twist_initiation'"),
        (["run", "--skills", "OPTS"], "manifest format version 9"),
        (["train-orient", "--options", "OPTS"], "manifest format version 9"),
    ],
)
def test_bad_options_stop_before_the_run_folder_is_made(
    argv: list[str], needle: str, tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    from dexgrip.hierarchy import OptionSet

    opts = OptionSet.hand_coded().save(tmp_path / "opts")
    manifest = json.loads((opts / "manifest.json").read_text())
    (opts / "manifest.json").write_text(json.dumps({**manifest, "format_version": 9}))
    out = tmp_path / "run"
    argv = [str(opts) if a == "OPTS" else a for a in argv]
    assert needle in cli_error([*argv, "--out", str(out)])
    assert not out.exists()  # so the corrected command can use the same --out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["run", *HC, "--seed", "-1"], "--seed: -1: a seed must be an integer >= 0"),
        (["run", *HC, "--set", "run.seed=-1"], "run.seed = -1: must be >= 0"),
        (["train-orient", "--hand-coded", "--seed", "-2"], "a seed must be an integer >= 0"),
        (["train-skill", "lift", "--seed", "-1"], "a seed must be an integer >= 0"),
        (["evaluate", "--skill", "lift", "--seed", "-1"], "a seed must be an integer >= 0"),
    ],
)
def test_a_negative_seed_is_refused_before_anything_is_made(
    argv: list[str], needle: str, tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    out = tmp_path / "run"
    extra = [] if argv[0] == "evaluate" else ["--out", str(out)]
    assert needle in cli_error([*argv, *extra])
    assert not out.exists()


def test_evaluate_names_an_agent_file_whose_q_table_is_nan(
    tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    import numpy as np

    run = tmp_path / "run"
    assert main(["run", "--out", str(run), *HC, "--no-plots"]) == 0
    path = run / "orient_agent.npz"
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["q"][...] = np.nan
    np.savez(path, **arrays)
    line = cli_error(["evaluate", str(run), "--episodes", "1"])
    assert "orient_agent.npz: array 'q' holds" in line and "NaN or infinite" in line


def test_sweep_ray_missing(tmp_path: Path, cli_error: Callable[[list[str]], str]) -> None:
    import importlib.util

    if importlib.util.find_spec("ray") is not None:
        pytest.skip("ray is installed")
    out = tmp_path / "sw"
    line = cli_error(["sweep", "--orient", "--ray", "--out", str(out)])
    assert 'pip install "dexgrip[ray]"' in line and not out.exists()


def test_refuses_non_empty_out_and_touches_nothing(
    tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    line = cli_error(["run", "--out", str(out), *HC])
    assert "not empty" in line and "--resume" in line and "--force" in line
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_resume_errors(tmp_path: Path, cli_error: Callable[[list[str]], str]) -> None:
    assert "needs --out" in cli_error(["run", "--resume"])
    (tmp_path / "empty").mkdir()
    assert "not a dexgrip run folder" in cli_error(
        ["run", "--resume", "--out", str(tmp_path / "empty")]
    )
    run = tmp_path / "run"
    assert main(["run", "--out", str(run), *HC, "--checkpoint-every", "1", "--no-plots"]) == 0
    line = cli_error(["run", "--resume", "--out", str(run), "--seed", "3"])
    assert "drop --seed" in line
    summary = (run / "summary.json").read_text()
    (run / "checkpoint" / "state.json").write_text("{ half a file")
    line = cli_error(["run", "--resume", "--out", str(run), "--quiet"])
    assert "corrupt checkpoint" in line and "--force" in line
    assert (run / "summary.json").read_text() == summary
    state = run / "checkpoint" / "state.json"
    state.write_text(json.dumps({"format": "dexgrip.checkpoint", "format_version": 1}))
    assert "lacks" in cli_error(["run", "--resume", "--out", str(run), "--quiet"])


def test_corrupt_agent_and_options(tmp_path: Path, cli_error: Callable[[list[str]], str]) -> None:
    run = tmp_path / "run"
    assert main(["run", "--out", str(run), *HC, "--no-plots"]) == 0
    (run / "orient_agent.npz").write_bytes(b"PK\x03\x04 not really a zip")
    assert "orient_agent.npz" in cli_error(["evaluate", str(run), "--episodes", "1"])
    (run / "options" / "manifest.json").write_text("{}")
    line = cli_error(["evaluate", "--options", str(run / "options"), "--agent", "x.npz"])
    assert "x.npz" in line or "manifest" in line


def test_hw_run_checks_the_policy_before_opening_the_bus(
    tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    from dexgrip.agents import QLearning
    from dexgrip.hierarchy import OptionSet
    from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, SKILL_OBSERVATION_SPACE

    opts = OptionSet.hand_coded().save(tmp_path / "opts")
    skill_agent = tmp_path / "lift.npz"
    QLearning(
        SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1, seed=0
    ).save(skill_agent)
    bus = ["--interface", "socketcan", "--channel", "no-such-can0"]  # would fail to open
    line = cli_error(["hw", "run", *bus, "--options", str(opts), "--agent", str(skill_agent)])
    assert "agent was made for observation_space" in line and "Discrete" in line
    (opts / "manifest.json").write_text("{not json")
    line = cli_error(["hw", "run", *bus, "--options", str(opts), "--agent", str(skill_agent)])
    assert "corrupt manifest" in line


def test_a_skill_agent_of_the_commanded_levels_is_run_on_them(tmp_path: Path) -> None:
    """The commanded levels have the measured levels' space: the agent's label, or else its
    record, gives the view; a record of a view the agent's space cannot be is refused."""
    from dexgrip.agents import SarsaLambda
    from dexgrip.cli._common import CliError, load_skill_policy
    from dexgrip.hierarchy.options import SKILL_ACTION_SPACE, SKILL_OBSERVATION_SPACE
    from dexgrip.training.skill_trainer import label_agent

    def agent(name: str, view: str | None) -> Path:
        a = SarsaLambda(
            SKILL_OBSERVATION_SPACE, SKILL_ACTION_SPACE, alpha=0.1, gamma=0.9, epsilon=0.1
        )
        if view is not None:
            label_agent(a, "lift", view)
        (tmp_path / name).mkdir()
        return a.save(tmp_path / name / "lift.npz")

    def record(path: Path, view: str) -> None:
        meta = {"skill": "lift", "config": {"observation": view}}
        path.with_suffix(".json").write_text(json.dumps(meta))

    assert load_skill_policy(agent("labelled", "commanded"), "lift")[1] == "commanded"
    assert load_skill_policy(agent("plain", None), "lift")[1] == "measured"
    old = agent("old", None)  # trained on the commanded levels before agents were labelled
    record(old, "commanded")
    assert load_skill_policy(old, "lift")[1] == "commanded"
    wrong = agent("wrong", None)
    record(wrong, "both")
    with pytest.raises(CliError, match="says observation 'both'"):
        load_skill_policy(wrong, "lift")
