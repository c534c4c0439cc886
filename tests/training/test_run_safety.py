"""A run folder has one writer: killed runs leave no process behind, locked folders refuse a
second writer, and a refused resume leaves the folder as it was."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dexgrip.training.run_folder import LOCK_FILE, RunFolder, RunFolderBusy, RunFolderError

pytestmark = pytest.mark.timeout(120)

#: The smallest learned run: 8 skills of 30 short episodes in 2 workers, one high-level episode.
TINY_LEARNED = """
[run]
workers = 2
skill_eval_episodes = 1
qualify_episodes = 0
checkpoint_every = 1
[orient]
episodes = 1
eval_episodes = 1
[skill]
episodes = 30
demo_episodes = 0
max_actions = 0
max_steps = 12
chain_prob = 0.0
observation = "measured"
"""
TINY_HAND = [
    "--skills", "hand-coded", "--episodes", "2", "--eval-episodes", "1", "--quiet", "--no-plots",
]  # fmt: skip


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "dexgrip.cli.main", *args]


def _env() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _session_members(sid: int) -> dict[int, str]:
    """Live (not zombie) processes of session ``sid``: pid -> command name."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        name, rest = stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :]
        fields = rest.split()  # state ppid pgrp session ...
        if fields[0] != "Z" and int(fields[3]) == sid:
            out[int(d.name)] = name
    return out


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in folder.rglob("*")
        if p.is_file()
    }


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs Linux /proc")
def test_kill_9_in_the_skill_phase_leaves_no_process_and_no_writer(tmp_path: Path) -> None:
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_LEARNED)
    run = tmp_path / "run"
    victim = subprocess.Popen(
        _cli("run", "--config", str(config), "--out", str(run), "--quiet", "--no-plots"),
        env=_env(),
        start_new_session=True,  # the run and everything it starts share session = its pid
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not list((run / "skills").glob("*.json")):  # a worker finished its first skill
        assert victim.poll() is None, "the run ended before a skill was written"
        assert time.monotonic() < deadline, "no skill was finished in time"
        time.sleep(0.02)
    children = _session_members(victim.pid)
    assert len(children) >= 3, children  # the run, its workers (and the resource tracker)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    finished = len(list((run / "skills").glob("*.json")))
    assert finished < 8, "killed too late: the skill phase had ended"

    deadline = time.monotonic() + 5
    while (alive := _session_members(victim.pid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive, f"processes outlived the killed run: {alive}"
    before = _snapshot(run)
    time.sleep(2.0)
    assert _snapshot(run) == before, "something went on writing into the run folder"
    assert json.loads((run / "run.json").read_text())["status"] == "running"
    assert (run / LOCK_FILE).is_file()  # left by the killed run: a stale lock, see below


def _hold_lock(folder: Path) -> subprocess.Popen[str]:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from dexgrip.training.run_folder import RunFolder\n"
            f"with RunFolder({str(folder)!r}).lock():\n"
            "    print('held', flush=True); sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    return holder


def test_a_second_writer_is_refused_naming_the_folder_and_the_holder(tmp_path: Path) -> None:
    run = tmp_path / "run"
    first = subprocess.run(_cli("run", *TINY_HAND, "--out", str(run)), env=_env())
    assert first.returncode == 0
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    holder = _hold_lock(run)
    try:
        for args in (["--resume"], [*TINY_HAND, "--force"]):
            res = subprocess.run(
                _cli("run", "--out", str(run), "--quiet", "--no-plots", *args),
                env=_env(),
                capture_output=True,
                text=True,
            )
            assert res.returncode == 2
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1, res.stderr
            assert f"{run} is in use by another dexgrip process (pid {holder.pid}" in lines[0]
        with pytest.raises(RunFolderBusy, match=f"pid {holder.pid}"):
            with RunFolder(run).lock():
                pass
        assert {
            p: p.read_bytes() for p in run.rglob("*") if p.is_file() and p.name != LOCK_FILE
        } == before
    finally:
        holder.communicate("", timeout=30)
    assert not (run / LOCK_FILE).exists()  # the holder ended cleanly: it removed its lock


def test_a_stale_lock_of_a_dead_process_does_not_block(tmp_path: Path) -> None:
    run = tmp_path / "run"
    holder = _hold_lock(run)
    holder.kill()
    holder.wait()
    assert (run / LOCK_FILE).read_text().strip() == str(holder.pid)  # left behind
    with RunFolder(run).lock():
        assert (run / LOCK_FILE).read_text().strip() == str(os.getpid())
    assert not (run / LOCK_FILE).exists()


def test_a_refused_resume_leaves_run_json_and_everything_else_as_it_was(tmp_path: Path) -> None:
    from dexgrip.training.pipeline import run_pipeline

    run = tmp_path / "run"
    assert subprocess.run(_cli("run", *TINY_HAND, "--out", str(run)), env=_env()).returncode == 0
    assert json.loads((run / "run.json").read_text())["status"] == "done"
    state = run / "checkpoint" / "state.json"
    good = state.read_text()
    timing = run / "timing.json"
    good_timing = timing.read_text()
    for broken, match in (
        ("timing", "timing.json: not a record of phase -> seconds"),
        ("checkpoint", "checkpoint lacks 'agent_file'"),
        ("agent", "truncated or corrupt agent file"),
        ("manifest", "not a dexgrip manifest"),
    ):
        timing.write_text(good_timing)
        if broken == "timing":
            timing.write_text(json.dumps({"freeze_phase_seconds": "soon"}))
        elif broken == "checkpoint":
            state.write_text(json.dumps({"format": "dexgrip.checkpoint", "format_version": 1}))
        elif broken == "agent":
            state.write_text(good)
            agent = run / "checkpoint" / json.loads(good)["agent_file"]
            agent.write_bytes(agent.read_bytes()[:200])
        else:
            (run / "options" / "manifest.json").write_text("[]")
        before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
        with pytest.raises(RunFolderError, match=match):
            run_pipeline(run, resume=True, quiet=True, plots=False)
        assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before, broken
