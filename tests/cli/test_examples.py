"""The example scripts run end to end on tiny budgets."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(120)


def _run(script: str, *args: str, cwd: Path) -> str:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    res = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


def test_quickstart(tmp_path: Path) -> None:
    out = _run("quickstart.py", "--out", "qs", "--episodes", "1", "--eval-episodes", "1",
               "--quiet", cwd=tmp_path)  # fmt: skip
    assert "success_rate" in out and (tmp_path / "qs" / "summary.json").is_file()


def test_train_skill(tmp_path: Path) -> None:
    out = _run("train_skill.py", "--episodes", "2", "--demo-episodes", "0", "--eval-episodes",
               "1", "--max-actions", "0", "--out", "a.npz", cwd=tmp_path)  # fmt: skip
    assert "saved a.npz" in out and (tmp_path / "a.npz").is_file()


def test_render_gait(tmp_path: Path) -> None:
    out = _run("render_gait.py", "--steps", "2", "--width", "64", "--height", "48", "--out",
               "g.gif", cwd=tmp_path)  # fmt: skip
    assert "3 frames" in out and (tmp_path / "g.gif").stat().st_size > 0


def test_baselines_tabular(tmp_path: Path) -> None:
    out = _run("baselines.py", "--skills", "lift", "--agents", "random,gait,tabular_paper",
               "--actions", "60", "--eval-episodes", "1", "--out", "bl", cwd=tmp_path)  # fmt: skip
    assert "lift          tabular_paper" in out
    rows = (tmp_path / "bl" / "baselines.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("skill,agent,seed,train_actions")


def test_baselines_deep_agents(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")  # the [baselines] extra, not in the test extra
    out = _run("baselines.py", "--skills", "rotate_right", "--agents", "dqn,ppo", "--actions",
               "64", "--eval-episodes", "1", "--out", "bl", cwd=tmp_path)  # fmt: skip
    assert "rotate_right  dqn" in out and "rotate_right  ppo" in out
