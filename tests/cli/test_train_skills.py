"""``dexgrip train-skills``: several skills, their files and the comparison table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dexgrip.cli.main import main


def test_train_skills_writes_each_skill_and_the_comparison(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "skills"
    argv = ["train-skills", str(out), "--skills", "rotate_left", "--max-actions", "20"]
    argv += ["--no-demos", "--eval-episodes", "1", "--workers", "1"]
    assert main(argv) == 0
    for suffix in ("npz", "csv", "json"):
        assert (out / f"rotate_left.{suffix}").is_file()
    report = json.loads((out / "results.json").read_text())
    assert set(report["skills"]["rotate_left"]) >= {"varied/learned", "grasp/hand-coded"}
    assert "chain/learned" in report and "chain_grasp/hand-coded" in report
    table = capsys.readouterr().out
    assert "| rotate_left | varied | learned |" in table
