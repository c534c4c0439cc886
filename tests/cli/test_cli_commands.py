"""Every command does its job on a tiny budget (hand-coded skills, few episodes)."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from dexgrip.agents import load_agent
from dexgrip.cli.main import main

pytestmark = pytest.mark.timeout(120)

HC = ["--skills", "hand-coded", "--episodes", "2", "--eval-episodes", "2", "--quiet"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    assert main(["run", "--out", str(out), *HC]) == 0
    return out


def test_run_writes_a_complete_folder(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in (
        "run.json",
        "config.toml",
        "config.json",
        "options/manifest.json",
        "orient_agent.npz",
        "curves/orient_train.csv",
        "curves/orient_eval.csv",
        "plots/fig7.png",
        "summary.json",
        "checkpoint/state.json",
    ):
        assert (run_dir / name).is_file(), name
    s = json.loads((run_dir / "summary.json").read_text())
    for key in (
        "success_rate",
        "median_high_level_actions",
        "median_low_level_actions",
        "drop_rate",
        "wall_seconds",
        "stable_after",
    ):
        assert key in s
    assert s["train_episodes"] == 2 and s["eval_episodes"] == 2
    assert json.loads((run_dir / "run.json").read_text())["status"] == "done"


def test_written_config_resolves_to_the_run_config(run_dir: Path) -> None:
    from dexgrip.training.config import load_toml, resolve
    from dexgrip.training.pipeline import load_run_config

    assert resolve(load_toml(run_dir / "config.toml")) == load_run_config(run_dir)


def test_train_orient_from_an_options_folder(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "hl"
    argv = ["train-orient", "--options", str(run_dir / "options"), "--out", str(out)]
    assert main([*argv, "--episodes", "1", "--eval-episodes", "1", "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["train_episodes"] == 1


def test_evaluate_run_folder(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval.json"
    assert main(["evaluate", str(run_dir), "--episodes", "1", "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["episodes"] == 1


def test_evaluate_gives_the_runs_own_evaluation(run_dir: Path, tmp_path: Path) -> None:
    """Seeded task by task as the pipeline's evaluation: the run's seed (0) + 10000 gives the
    summary of its own evaluation, in one process or in two."""
    run = json.loads((run_dir / "summary.json").read_text())
    keys = ("median_low_level_actions", "median_high_level_actions", "success_rate", "drop_rate")
    for workers in ("1", "2"):
        out = tmp_path / f"eval{workers}.json"
        argv = ["evaluate", str(run_dir), "--episodes", "2", "--seed", "10000", "--quiet"]
        assert main([*argv, "--workers", workers, "--json", str(out)]) == 0
        ours = json.loads(out.read_text())
        assert {k: ours[k] for k in keys} == {k: run[k] for k in keys}


def test_evaluate_hand_coded_skill(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The gait from the starts the pipeline's skill trains on (task starts for a twist),
    unless --task-prob says otherwise; the starts are in the summary."""
    out = tmp_path / "gait.json"
    assert main(["evaluate", "--skill", "rotate_right", "--episodes", "1", "--json", str(out)]) == 0
    assert "progress_per_action" in capsys.readouterr().out
    summary = json.loads(out.read_text())
    assert (summary["task_prob"], summary["max_steps"]) == (0.5, 40)
    argv = ["evaluate", "--skill", "lift", "--episodes", "1", "--task-prob", "0.25"]
    assert main([*argv, "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert (summary["task_prob"], summary["max_steps"]) == (0.25, 25)


def test_plot(run_dir: Path, tmp_path: Path) -> None:
    assert main(["plot", str(run_dir), str(run_dir), "--out", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "fig7.png").stat().st_size > 1000


def test_render_gif(tmp_path: Path, run_dir: Path) -> None:
    import imageio.v2 as imageio

    gif = tmp_path / "rr.gif"
    argv = ["render", "--skill", "rotate_right", "--steps", "3", "--width", "64", "--height", "48"]
    assert main([*argv, "--out", str(gif)]) == 0
    frames = imageio.mimread(gif)
    assert len(frames) == 4 and frames[0].shape[:2] == (48, 64)
    assert np.asarray(frames[-1]).std() > 0  # not a blank frame
    mp4 = tmp_path / "hl.mp4"
    argv = ["render", "--run", str(run_dir), "--max-options", "1", "--width", "64", "--height",
            "48", "--out", str(mp4)]  # fmt: skip
    assert main(argv) == 0 and mp4.stat().st_size > 0


def test_train_skill(tmp_path: Path, run_dir: Path, cli_error: Callable[[list[str]], str]) -> None:
    out = tmp_path / "skill"
    argv = ["train-skill", "rotate_left", "--episodes", "2", "--eval-episodes", "1", "--quiet"]
    argv += ["--set", "demo_episodes=0", "--set", "max_steps=5", "--out", str(out)]
    assert main(argv) == 0
    rec = json.loads((out / "rotate_left.json").read_text())
    assert rec["episodes"] == 2 and rec["config"]["demo_episodes"] == 0
    assert (out / "rotate_left.npz").is_file() and (out / "rotate_left.csv").is_file()
    agent = str(out / "rotate_left.npz")
    summary = tmp_path / "skill.json"
    argv = ["evaluate", "--skill", "rotate_left", "--agent", agent, "--episodes", "1"]
    assert main([*argv, "--json", str(summary)]) == 0
    assert json.loads(summary.read_text())["max_steps"] == 5  # its own training starts
    record = json.loads((out / "config.json").read_text())
    record["config"]["a_key_of_another_version"] = 1  # only the start settings are read
    (out / "config.json").write_text(json.dumps(record))
    assert main([*argv, "--json", str(summary)]) == 0
    assert json.loads(summary.read_text())["starts_from"] == "record"
    line = cli_error(["evaluate", "--skill", "lift", "--agent", agent, "--episodes", "1"])
    assert "trained for skill 'rotate_left'" in line and "--skill rotate_left" in line
    high_level = str(run_dir / "orient_agent.npz")
    line = cli_error(["evaluate", "--skill", "lift", "--agent", high_level, "--episodes", "1"])
    assert "not a skill agent" in line and "Discrete(33)" in line
    gif = str(tmp_path / "learned.gif")
    argv = ["render", "--skill", "rotate_left", "--agent", agent, "--steps", "2", "--width", "32"]
    assert main([*argv, "--height", "24", "--out", gif]) == 0


def test_train_skill_in_the_task(tmp_path: Path, cli_error: Callable[[list[str]], str]) -> None:
    out = tmp_path / "in_task"
    argv = ["train-skill", "rotate_y_pos", "--max-actions", "20", "--eval-episodes", "1"]
    argv += ["--set", 'objective="task"', "--set", "demo_episodes=2", "--set", "cost_tasks=2"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0  # lower's refusal is not this skill's
    rec = json.loads((out / "rotate_y_pos.json").read_text())
    assert rec["config"]["objective"] == "task" and rec["config"]["gamma"] == 1.0
    assert len(rec["cost_to_go"]["costs"]) == 33 and rec["env_steps"] >= 20
    line = cli_error(["train-skill", "lower", "--set", 'objective="task"', "--quiet"])
    assert "skill lower cannot learn in the task" in line


def test_sweep_orient(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    argv = ["sweep", "--orient", "--grid", "alpha=0.2,0.5", "--episodes", "1"]
    argv += ["--eval-episodes", "1", "--workers", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    rows = json.loads((out / "sweep.json").read_text())
    assert [r["alpha"] for r in rows] == [0.2, 0.5]
    assert (out / "sweep.csv").read_text().startswith("target,seed,alpha")


def test_sweep_skill_trial_writes_the_skill_files(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    argv = ["sweep", "--skill", "lift", "--agents", "QLearning", "--episodes", "2"]
    argv += ["--eval-episodes", "1", "--workers", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    trial = out / "trial-000"
    assert sorted(p.name for p in trial.iterdir()) == [
        "lift.csv",
        "lift.json",
        "lift.npz",
        "result.json",
    ]
    record = json.loads((trial / "lift.json").read_text())
    row = json.loads((out / "sweep.json").read_text())[0]
    assert row["eval_success_rate"] == record["eval_success_rate"]
    assert row["env_steps"] == record["env_steps"] > 0
    assert load_agent(trial / "lift.npz").n_actions == 49


def test_sweep_on_ray_matches_local_processes(tmp_path: Path) -> None:
    """``--ray`` runs the same trials as local processes (skipped where Ray is not installed:
    ``pip install "dexgrip[ray]"``)."""
    ray = pytest.importorskip("ray")
    argv = ["sweep", "--orient", "--grid", "epsilon=0.05,0.2", "--episodes", "2"]
    argv += ["--eval-episodes", "1", "--quiet"]
    assert main([*argv, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        assert main([*argv, "--ray", "--out", str(tmp_path / "ray")]) == 0
    finally:
        ray.shutdown()

    def results(folder: str) -> list[dict[str, object]]:
        rows = json.loads((tmp_path / folder / "sweep.json").read_text())
        return [{k: v for k, v in r.items() if k not in ("wall_seconds", "folder")} for r in rows]

    local, remote = results("local"), results("ray")
    assert [r["epsilon"] for r in remote] == [0.05, 0.2]
    assert remote == local


def test_sweep_resume_runs_only_unfinished_trials(
    tmp_path: Path, cli_error: Callable[[list[str]], str]
) -> None:
    out = tmp_path / "sw"
    argv = ["sweep", "--orient", "--grid", "epsilon=0.1,0.2", "--episodes", "1"]
    argv += ["--eval-episodes", "1", "--workers", "1", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    kept = out / "trial-000" / "result.json"
    row = json.loads(kept.read_text())
    row["wall_seconds"] = -1.0  # a mark: a resumed sweep must not run this trial again
    kept.write_text(json.dumps(row))
    (out / "trial-001" / "result.json").unlink()  # as if killed during the second trial
    resume = ["sweep", "--out", str(out), "--resume", "--workers", "1", "--quiet"]
    assert main(resume) == 0
    rows = json.loads((out / "sweep.json").read_text())
    assert [r["epsilon"] for r in rows] == [0.1, 0.2]
    assert rows[0]["wall_seconds"] == -1.0 and rows[1]["wall_seconds"] > 0
    assert (out / "trial-001" / "result.json").is_file()
    assert "drop --grid" in cli_error([*resume, "--grid", "alpha=0.3"])
    none = ["sweep", "--out", str(tmp_path / "none"), "--resume"]
    assert "not a sweep folder" in cli_error(none)
    kept.write_text("{")
    line = cli_error(resume)
    assert "trial-000" in line and "damaged" in line and "delete it" in line


def test_reproduce_timing_and_fig7(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "timing"
    assert main(["reproduce", "timing", "--run", str(run_dir), "--out", str(out)]) == 0
    text = (out / "timing.md").read_text()
    speed = json.loads((run_dir / "summary.json").read_text())["timing"]["physics_steps_per_second"]
    assert "high level" in text and f"ran {speed['start']:.0f} `mj_step` calls/s before" in text
    assert json.loads((out / "timing.json").read_text())["physics_steps_per_second"] == speed
    old = tmp_path / "old-run"  # a run by a version that did not probe the machine
    old.mkdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    del summary["timing"]["physics_steps_per_second"]
    (old / "summary.json").write_text(json.dumps(summary))
    assert main(["reproduce", "timing", "--run", str(old), "--out", str(tmp_path / "t2")]) == 0
    assert "mj_step" not in (tmp_path / "t2" / "timing.md").read_text()
    assert (
        json.loads((tmp_path / "t2" / "timing.json").read_text())["physics_steps_per_second"]
        is None
    )
    f7 = tmp_path / "fig7"
    argv = ["reproduce", "fig7", "--quick", "--episodes", "2", "--seeds", "0", "--workers", "1"]
    assert main([*argv, "--out", str(f7), "--quiet"]) == 0
    assert (f7 / "fig7.png").is_file()
    assert (f7 / "fig7.csv").read_text().splitlines()[0].startswith("seed,episode")


def test_hw_over_a_simulated_controller(
    run_dir: Path, capsys: pytest.CaptureFixture[str], cli_error: Callable[[list[str]], str]
) -> None:
    from dexgrip.backends.can.testing import ThreadGuard

    with ThreadGuard():
        assert main(["hw", "check", "--sim"]) == 0
        assert main(["hw", "jog", "--sim", "--finger", "2", "--actor", "bend", "--deg", "5"]) == 0
        assert main(["hw", "run", "--sim", "--run", str(run_dir), "--max-options", "1"]) == 0
        out = capsys.readouterr().out
        assert main(["hw", "run", "--sim", "--skill", "rotate_left", "--steps", "3"]) == 0
        assert "episode 0: 3 actions" in capsys.readouterr().out
        wrong = [
            "hw",
            "run",
            "--sim",
            "--skill",
            "lift",
            "--agent",
            str(run_dir / "orient_agent.npz"),
        ]
        assert "not a skill agent" in cli_error(wrong)
    assert "check ok" in out and "finger 2 bend" in out and "episode 0" in out


def test_reproduce_fig6_quick(tmp_path) -> None:
    from dexgrip.cli.main import main

    out = tmp_path / "f6"
    argv = ["reproduce", "fig6", "--quick", "--episodes", "4", "--seeds", "0-1"]
    assert main([*argv, "--variant", "scratch", "--out", str(out), "--quiet"]) == 0
    assert all((out / f"fig6.{ext}").is_file() for ext in ("csv", "png", "md"))
    with (out / "fig6.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {(r["variant"], r["seed"]) for r in rows} == {("scratch", "0"), ("scratch", "1")}


def test_reproduce_refuses_bad_seeds(cli_error: Callable[[list[str]], str]) -> None:
    assert "'4-0': a range runs upwards, e.g. 0-4" in cli_error(
        ["reproduce", "fig5", "--seeds", "4-0"]
    )
    assert "'x' is not a seed" in cli_error(["reproduce", "fig6", "--seeds", "x"])
    assert "takes --seeds, e.g. --seeds 0-4" in cli_error(["reproduce", "fig5", "--seed", "3"])


def test_robustness_writes_its_report(tmp_path) -> None:
    """``dexgrip robustness`` on the gaits: CSV, Markdown and PNG, one row per (range, skill or
    task), each skill at 100% of its own nominal speed on the nominal gripper."""
    import csv

    from dexgrip.cli.main import main

    out = tmp_path / "rob"
    flags = ["--skill-episodes", "1", "--task-episodes", "1", "--randomized-only", "--quiet"]
    code = main(["robustness", "--out", str(out), *flags])
    assert code == 0
    with (out / "robustness.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["condition"], r["subject"]) for r in rows[:2]] == [
        ("nominal", "lift"),
        ("nominal", "rotate_x_pos"),
    ]
    assert {r["condition"] for r in rows} == {"nominal", "randomized"}
    assert len(rows) == 2 * 9
    nominal = [r for r in rows if r["condition"] == "nominal" and r["subject"] != "task"]
    assert all(float(r["relative_speed"]) == 1.0 for r in nominal)
    task = [r for r in rows if r["subject"] == "task"]
    assert all(0.0 <= float(r["true_success_rate"]) <= 1.0 for r in task)
    assert (out / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    assert "| condition |" in (out / "robustness.md").read_text()
    assert main(["robustness", "--out", str(out), "--quiet"]) == 2  # not empty: refused


def test_evaluate_on_randomised_grippers_reports_true_success(run_dir: Path, tmp_path) -> None:
    from dexgrip.cli.main import main

    out = tmp_path / "eval.json"
    flags = ["--episodes", "2", "--randomize", "--sensors", "realistic", "--quiet"]
    assert main(["evaluate", str(run_dir), *flags, "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["randomized"] is True and summary["sensors"] == "realistic"
    assert 0.0 <= summary["true_success_rate"] <= 1.0 and summary["episodes"] == 2
    assert main(["evaluate", "--skill", "lift", "--randomize", "--quiet"]) == 2
