"""The main job: run folders that lose nothing, and --resume after kill -9 ends the same."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dexgrip.constants import SKILLS
from dexgrip.training.config import resolve
from dexgrip.training.pipeline import load_run_config, run_pipeline
from dexgrip.training.run_folder import RunFolderError
from dexgrip.training.summary import phase_seconds

pytestmark = pytest.mark.timeout(120)

TINY = [
    "--skills", "hand-coded", "--episodes", "5", "--eval-episodes", "2",
    "--checkpoint-every", "2", "--quiet", "--no-plots",
]  # fmt: skip
SUMMARY_KEYS = {
    "success_rate",
    "median_high_level_actions",
    "median_low_level_actions",
    "drop_rate",
    "wall_seconds",
    "stable_after",
    "robust_after",
    "greedy_checks",
}


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "dexgrip.cli.main", *args]


def _env() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _comparable(summary: dict) -> dict:
    """The summary without wall-clock times and the machine's speed."""
    out = {k: v for k, v in summary.items() if k not in ("wall_seconds", "timing", "skills")}
    out["timing_steps"] = {
        k: v
        for k, v in summary["timing"].items()
        if "seconds" not in k and k != "physics_steps_per_second"
    }
    out["skills"] = {
        s: {k: v for k, v in m.items() if "seconds" not in k} for s, m in summary["skills"].items()
    }
    return out


def _npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _same_npz(a: Path, b: Path) -> None:
    x, y = _npz(a), _npz(b)
    assert x.keys() == y.keys()
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def test_resume_after_sigkill_ends_like_an_uninterrupted_run(tmp_path: Path) -> None:
    ref_dir, run_dir = tmp_path / "ref", tmp_path / "killed"
    ref = subprocess.Popen(_cli("run", *TINY, "--out", str(ref_dir)), env=_env())
    victim = subprocess.Popen(_cli("run", *TINY, "--out", str(run_dir)), env=_env())
    state = run_dir / "checkpoint" / "state.json"
    deadline = time.monotonic() + 90
    while not state.exists():
        assert victim.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.02)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    assert victim.returncode == -signal.SIGKILL
    assert not (run_dir / "summary.json").exists(), "killed too late: the run had finished"
    step = json.loads(state.read_text())["step"]
    assert 2 <= step < 7
    for f in run_dir.rglob("*.json"):  # a kill never leaves a half-written file
        json.loads(f.read_text())

    resumed = subprocess.run(
        _cli("run", "--out", str(run_dir), "--resume", "--quiet", "--no-plots"),
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert ref.wait(timeout=90) == 0
    assert not list(run_dir.rglob("*.tmp"))

    a = json.loads((ref_dir / "summary.json").read_text())
    b = json.loads((run_dir / "summary.json").read_text())
    assert SUMMARY_KEYS <= a.keys()
    assert _comparable(a) == _comparable(b)
    assert a["greedy_checks"] == 3  # after training episodes 2, 4 and the last, 5
    for name in ("orient_train.csv", "orient_eval.csv", "orient_checks.csv"):
        assert (ref_dir / "curves" / name).read_text() == (run_dir / "curves" / name).read_text()
    _same_npz(ref_dir / "orient_agent.npz", run_dir / "orient_agent.npz")
    assert json.loads((run_dir / "run.json").read_text())["status"] == "done"


def test_learned_skills_are_checkpointed_per_skill(tmp_path: Path) -> None:
    layer = {
        "run": {
            "workers": 2,
            "skill_eval_episodes": 1,
            "checkpoint_every": 1,
            "qualify_episodes": 0,
        },
        "orient": {"episodes": 1, "eval_episodes": 1},
        "skill": {
            "episodes": 2,
            "demo_episodes": 0,
            "max_actions": 0,
            "max_steps": 5,
            "chain_prob": 0.0,
            "observation": "measured",
        },
    }
    cfg = resolve(layer)
    a = tmp_path / "a"
    summary = run_pipeline(a, cfg, quiet=True, plots=False)
    assert set(summary["skills"]) == set(SKILLS)
    assert summary["timing"]["skills_env_steps"] > 0
    phases = json.loads((a / "timing.json").read_text())
    assert phases.keys() == {"skills_phase_seconds", "freeze_phase_seconds"}
    assert summary["timing"]["skills_wall_seconds"] == phases["skills_phase_seconds"] > 0
    speed = summary["timing"]["physics_steps_per_second"]
    assert speed.keys() == {"start", "end"} and all(v > 1000 for v in speed.values())
    for name in ("config.toml", "config.json", "summary.json", "options/manifest.json"):
        assert (a / name).is_file(), name
    assert load_run_config(a) == cfg
    frozen = json.loads((a / "options" / "manifest.json").read_text())["options"]
    learned = [o for o in frozen if o["source"] == "agent"]
    assert len(learned) == len(SKILLS)  # no qualification: all kept
    assert all(o["home_at_end"] and not o["stop_at_home"] for o in learned[:-1])
    assert learned[-1]["skill"] == "lower" and learned[-1]["stop_at_home"]

    # as if killed after six skills: two skills unfinished, nothing of the high level yet
    b = tmp_path / "b"
    shutil.copytree(a, b)
    for p in ("summary.json", "orient_agent.npz"):
        (b / p).unlink()
    for p in ("checkpoint", "options", "curves"):
        shutil.rmtree(b / p)
    for s in ("lift", "lower"):
        (b / "skills" / f"{s}.json").unlink()
        (b / "skills" / f"{s}.npz").unlink()
    before = {s: (b / "skills" / f"{s}.json").read_text() for s in SKILLS[1:-1]}
    again = run_pipeline(b, resume=True, quiet=True, plots=False)
    assert _comparable(again) == _comparable(summary)
    for s in SKILLS[1:-1]:  # finished skills were not retrained
        assert (b / "skills" / f"{s}.json").read_text() == before[s]
    for s in SKILLS:
        _same_npz(a / "skills" / f"{s}.npz", b / "skills" / f"{s}.npz")


def test_resume_refuses_another_config_and_foreign_folders(tmp_path: Path) -> None:
    cfg = resolve({"run": {"skills": "hand-coded"}, "orient": {"episodes": 1, "eval_episodes": 1}})
    run_pipeline(tmp_path / "r", cfg, quiet=True, plots=False)
    other = resolve({"run": {"skills": "hand-coded"}, "orient": {"episodes": 2}})
    with pytest.raises(RunFolderError, match="another config"):
        run_pipeline(tmp_path / "r", other, resume=True, quiet=True)
    with pytest.raises(RunFolderError, match="not empty"):
        run_pipeline(tmp_path / "r", cfg, quiet=True)
    (tmp_path / "x").mkdir()
    with pytest.raises(RunFolderError, match="not a dexgrip run folder"):
        run_pipeline(tmp_path / "x", resume=True, quiet=True)


def test_resume_refuses_a_run_started_with_other_defaults(tmp_path: Path) -> None:
    """A run folder from a version with other defaults (here: before ``orient.symmetry``
    existed, and with another default bonus) is not resumed with today's."""
    from dexgrip.training.pipeline import changed_defaults

    cfg = resolve({"run": {"skills": "hand-coded"}, "orient": {"episodes": 2, "eval_episodes": 1}})
    run = tmp_path / "r"
    summary = run_pipeline(run, cfg, quiet=True, plots=False)
    assert summary["mirror_symmetry"]  # hand-coded options: the mirror applies
    assert changed_defaults(run, load_run_config(run)) == []
    original = (run / "config.json").read_text()
    data = json.loads(original)
    del data["resolved"]["orient"]["symmetry"]
    data["resolved"]["orient"]["bonus"] = 0.0
    del data["layer"]["orient"]["symmetry"]
    del data["layer"]["orient"]["bonus"]
    (run / "config.json").write_text(json.dumps(data))
    (run / "curves" / ".orient_eval.csv.x1.tmp").write_text("half")  # a crash left it
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert changed_defaults(run, load_run_config(run)) == ["orient.bonus", "orient.symmetry"]
    with pytest.raises(
        RunFolderError, match=r"other defaults \(orient.bonus, orient.symmetry: today they"
    ):
        run_pipeline(run, resume=True, quiet=True)
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before  # .tmp too
    (run / "config.json").write_text(original)  # today's defaults: the resume is accepted
    again = run_pipeline(run, resume=True, quiet=True, plots=False)
    assert again["success_rate"] == summary["success_rate"]
    assert not any(run.rglob("*.tmp"))  # and only then are the crash's temporaries removed


def test_config_json_records_the_option_settings_and_gaits(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What an option gets from its gait or from the learned-option defaults is recorded, so
    a resume sees when today's differ."""
    from dexgrip.envs import scripted
    from dexgrip.hierarchy import options
    from dexgrip.training.pipeline import changed_defaults

    learned = resolve({"option": {"max_steps": 24}}).to_dict()["resolved_options"]
    lift = learned["lift"]["learned"]
    assert lift["home_at_end"] and lift["max_steps"] == 24 and lift["observation"] == "both"
    assert learned["rotate_right"]["hand_coded"]["quantum"] == 6  # the gait it falls back to
    twist = [list(pair) for pair in scripted.SCRIPTS["rotate_right"].cycle]
    assert learned["rotate_right"]["hand_coded"]["gait"]["cycle"] == twist
    cfg = resolve({"run": {"skills": "hand-coded"}, "orient": {"episodes": 1, "eval_episodes": 1}})
    assert "learned" not in cfg.to_dict()["resolved_options"]["lift"]
    run = tmp_path / "r"
    run_pipeline(run, cfg, quiet=True, plots=False)
    assert changed_defaults(run, cfg) == []
    slower = scripted.Script((), scripted.SCRIPTS["rotate_left"].cycle * 2)
    monkeypatch.setitem(scripted.SCRIPTS, "rotate_left", slower)
    assert changed_defaults(run, cfg) == [
        "resolved_options.rotate_left.hand_coded.gait.cycle",
        "resolved_options.rotate_left.hand_coded.quantum",  # (max_steps stays 36)
    ]
    monkeypatch.undo()
    monkeypatch.setattr(options, "LEARNED_DEFAULTS", {"home_at_end": False})
    assert resolve({}).to_dict()["resolved_options"]["lift"]["learned"]["home_at_end"] is False
    lower = resolve({}).to_dict()["resolved_options"]["lower"]["learned"]
    assert lower["stop_at_home"] and not lower["home_at_end"]  # lower leaves the grasp
    # without qualification no gait is built: [option] values only the gaits refuse still work
    short = resolve({"run": {"qualify_episodes": 0}, "option": {"max_steps": 2}}).to_dict()
    assert short["resolved_options"]["lift"] == {
        "learned": {**short["resolved_options"]["lift"]["learned"], "max_steps": 2}
    }


def _crash_after_checkpoint(
    n: int, out: Path, cfg: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Run the pipeline into ``out`` and interrupt it right after its ``n``-th checkpoint."""
    from dexgrip.training.run_folder import RunFolder

    real = RunFolder.save_checkpoint
    calls = {"n": 0}

    def crashing(self: RunFolder, state: dict, agent: object) -> Path:
        path = real(self, state, agent)
        calls["n"] += 1
        if calls["n"] == n:
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(RunFolder, "save_checkpoint", crashing)
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(out, cfg, quiet=True, plots=False)
    monkeypatch.setattr(RunFolder, "save_checkpoint", real)


def test_crash_during_evaluation_resumes_to_the_same_result(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:

    cfg = resolve(
        {
            "run": {"skills": "hand-coded", "checkpoint_every": 1},
            "orient": {"episodes": 2, "eval_episodes": 3},
        }
    )
    ref = run_pipeline(tmp_path / "ref", cfg, quiet=True, plots=False)
    _crash_after_checkpoint(4, tmp_path / "b", cfg, monkeypatch)  # 2 training + 2 evaluation
    state = json.loads((tmp_path / "b" / "checkpoint" / "state.json").read_text())
    assert state["phase"] == "eval" and len(state["rows"]["eval"]) == 2
    again = run_pipeline(tmp_path / "b", resume=True, quiet=True, plots=False)
    assert _comparable(again) == _comparable(ref)
    for name in ("orient_train.csv", "orient_eval.csv"):
        assert (tmp_path / "ref" / "curves" / name).read_text() == (
            tmp_path / "b" / "curves" / name
        ).read_text()


def test_the_freezing_is_timed_once_and_kept_by_a_resumed_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from dexgrip.training import pipeline

    real = pipeline.freeze_options

    def slow_freeze(folder: object, cfg: object) -> object:
        time.sleep(0.3)  # a qualification's worth of waiting, as the timer sees it
        return real(folder, cfg)

    monkeypatch.setattr(pipeline, "freeze_options", slow_freeze)
    cfg = resolve(
        {
            "run": {"skills": "hand-coded", "checkpoint_every": 1},
            "orient": {"episodes": 2, "eval_episodes": 2},
        }
    )
    out = tmp_path / "b"
    _crash_after_checkpoint(1, out, cfg, monkeypatch)
    stored = json.loads((out / "timing.json").read_text())["freeze_phase_seconds"]
    assert 0.3 <= stored < 30
    monkeypatch.setattr(pipeline, "freeze_options", real)
    again = run_pipeline(out, resume=True, quiet=True, plots=False)
    timing = again["timing"]
    assert timing["freeze_seconds"] == stored  # the resumed segment found the options frozen
    phases = ("skills_wall", "freeze", "orient_train", "check", "evaluate", "randomized_evaluate")
    assert again["wall_seconds"] >= sum(timing[f"{k}_seconds"] for k in phases)
    assert phase_seconds(timing) == pytest.approx(sum(timing[f"{k}_seconds"] for k in phases))
    assert phase_seconds({**timing, "freeze_seconds": None}) == pytest.approx(
        phase_seconds(timing) - stored
    )  # options frozen by a version that did not time it


def test_crash_during_training_resumes_with_the_same_greedy_checks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:

    cfg = resolve(
        {
            "run": {"skills": "hand-coded", "checkpoint_every": 1},
            "orient": {"episodes": 4, "eval_episodes": 2, "check_every": 2, "check_episodes": 3},
        }
    )
    ref = run_pipeline(tmp_path / "ref", cfg, quiet=True, plots=False)
    assert ref["greedy_checks"] == 2
    _crash_after_checkpoint(3, tmp_path / "b", cfg, monkeypatch)  # 3 episodes, 1 check done
    state = json.loads((tmp_path / "b" / "checkpoint" / "state.json").read_text())
    assert len(state["rows"]["train"]) == 3 and len(state["rows"]["checks"]) == 1
    shutil.copytree(tmp_path / "b", tmp_path / "old")  # as if made before the checks existed
    del state["rows"]["checks"]
    (tmp_path / "old" / "checkpoint" / "state.json").write_text(json.dumps(state))
    old = run_pipeline(tmp_path / "old", resume=True, quiet=True, plots=False)
    assert old["robust_after"] is None and old["greedy_checks"] == 0  # no partial series
    again = run_pipeline(tmp_path / "b", resume=True, quiet=True, plots=False)
    assert _comparable(again) == _comparable(ref)
    name = "orient_checks.csv"
    assert (tmp_path / "ref" / "curves" / name).read_text() == (
        tmp_path / "b" / "curves" / name
    ).read_text()


def test_greedy_checks_in_worker_processes_equal_those_in_one(tmp_path: Path) -> None:
    orient = {"episodes": 4, "eval_episodes": 2, "check_every": 1, "check_episodes": 3}
    rows = []
    for workers in (1, 2):
        cfg = resolve({"run": {"skills": "hand-coded", "workers": workers}, "orient": orient})
        summary = run_pipeline(tmp_path / str(workers), cfg, quiet=True, plots=False)
        assert summary["greedy_checks"] == 4
        rows.append((tmp_path / str(workers) / "curves" / "orient_checks.csv").read_text())
    assert rows[0] == rows[1]
    assert len(rows[0].splitlines()) == 5  # a header and a row after each episode, in order


def test_skills_must_be_freezable_before_training() -> None:
    from dexgrip.training.config import ConfigError
    from dexgrip.training.pipeline import check_skills_freezable, freezable_config

    warnings: list[str] = []
    cfg = freezable_config(resolve({}), warn=warnings.append)
    check_skills_freezable(cfg)  # the defaults always end freezable (fallback: measured)
    assert not warnings or cfg.skill["observation"] == "measured"
    commanded = {"skill": {"observation": "commanded"}}  # an option's view too
    assert freezable_config(resolve(commanded)).skill["observation"] == "commanded"
    with pytest.raises(ConfigError, match=r"observes 'commanded'"):  # no gait to follow on it
        freezable_config(resolve({**commanded, "run": {"min_visits": 3}}))


def test_min_visits_needs_learned_skills_that_see_the_commanded_levels() -> None:
    from dexgrip.training.config import ConfigError
    from dexgrip.training.preflight import check_options

    check_options(resolve({"run": {"min_visits": 3}}))  # the default skills observe "both"
    with pytest.raises(ConfigError, match=r"skill rotate_x_pos observes 'measured'"):
        check_options(
            resolve(
                {"run": {"min_visits": 3}, "skill": {"rotate_x_pos": {"observation": "measured"}}}
            )
        )
    with pytest.raises(ConfigError, match=r"run\.skills = 'hand-coded'"):
        check_options(resolve({"run": {"min_visits": 3, "skills": "hand-coded"}}))


def test_skills_that_learn_in_the_task_need_the_default_options_and_margins() -> None:
    from dexgrip.training.config import ConfigError
    from dexgrip.training.preflight import check_options

    layer = {"skill": {"rotate_y_neg": {"objective": "task"}}}
    check_options(resolve(layer))
    with pytest.raises(
        ConfigError, match=r"skill rotate_y_neg learns in the task.*changes option\.min_steps"
    ):
        check_options(resolve({**layer, "option": {"min_steps": 2}}))
    with pytest.raises(ConfigError, match=r"changes orient\.margin;"):
        check_options(resolve({**layer, "orient": {"margin": 3.0}}))
    check_options(resolve({"option": {"min_steps": 2}}))  # no skill learns in the task
    check_options(resolve({**layer, "option": {"home_at_end": True}}))  # the default value


@pytest.mark.parametrize("mode", ["measured", "commanded", "both"])
def test_preflight_says_what_freezing_an_untrained_agent_does(mode: str, tmp_path: Path) -> None:
    """The pre-flight check builds no agent; its verdict must match a real freeze and load of
    an untrained agent of every skill in that observation mode."""
    from dexgrip.envs.observations import OPTION_VIEWS
    from dexgrip.hierarchy import OptionSet
    from dexgrip.training.config import ConfigError
    from dexgrip.training.freezing import learned_option
    from dexgrip.training.pipeline import check_skills_freezable
    from dexgrip.training.skill_trainer import make_agent
    from dexgrip.training.skill_training_env import make_skill_env

    cfg = resolve({"skill": {"observation": mode}})
    try:
        check_skills_freezable(cfg)
        preflight_ok = True
    except ConfigError:
        preflight_ok = False
    try:
        for skill in SKILLS:
            scfg = cfg.skill_config(skill)
            env = make_skill_env(skill, observation=mode)
            make_agent(env, scfg).save(tmp_path / f"{skill}.npz")
            env.close()
        options = OptionSet([learned_option(tmp_path, s, cfg) for s in SKILLS])
        OptionSet.load(options.save(tmp_path / "options"))
        frozen = True
    except (TypeError, ValueError):
        frozen = False
    assert preflight_ok == frozen == (mode in OPTION_VIEWS)


def test_twist_initiation_reaches_the_frozen_options(tmp_path: Path) -> None:
    from dexgrip.hierarchy import OptionSet

    layer = {"run": {"skills": "hand-coded"}, "orient": {"episodes": 1, "eval_episodes": 1}}
    run_pipeline(tmp_path / "top", resolve(layer), quiet=True, plots=False)
    anywhere = {**layer, "option": {"twist_initiation": "held"}}
    run_pipeline(tmp_path / "held", resolve(anywhere), quiet=True, plots=False)
    top = OptionSet.load(tmp_path / "top" / "options")
    held = OptionSet.load(tmp_path / "held" / "options")
    assert [o.initiation for o in top] == ["down"] + ["held"] * 4 + ["top"] * 2 + ["held"]
    assert [o.initiation for o in held] == ["down"] + ["held"] * 7


def test_skill_screen_compares_with_the_gait_on_the_same_starts() -> None:
    from dexgrip.training.pipeline import MAX_SKILL_DROP_RATE, screen_skill

    def record(learned: float, gait: float | None = None) -> dict:
        out: dict = {"metrics": {"drop_rate": learned}}
        if gait is not None:
            out["gait_metrics"] = {"drop_rate": gait}
        return out

    assert screen_skill(record(MAX_SKILL_DROP_RATE)) is None  # at the threshold: tried
    assert screen_skill(record(0.15)) == {"drop_rate": 0.15, "gait_drop_rate": 0.0}  # older run
    assert screen_skill(record(0.15, gait=0.2)) is None  # the gait drops more from these starts
    assert screen_skill(record(0.15, gait=0.15)) is None
    assert screen_skill(record(0.25, gait=0.15)) == {"drop_rate": 0.25, "gait_drop_rate": 0.15}
    assert screen_skill({}) is not None  # no evaluation at all: not tried
    in_task = {**record(0.9), "config": {"objective": "task"}}
    assert screen_skill(in_task) is None  # judged in the task only
