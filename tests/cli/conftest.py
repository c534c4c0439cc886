"""Fixtures shared by the CLI tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from dexgrip.cli.main import main


@pytest.fixture
def cli_error(capsys: pytest.CaptureFixture[str]) -> Callable[[list[str]], str]:
    """Run ``dexgrip ARGV`` expecting a usage error: exit code 2, no traceback; returns the
    last line of stderr (the one-line message)."""

    def run(argv: list[str]) -> str:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse errors
            code = exc.code
        cap = capsys.readouterr()
        assert code == 2, cap
        assert "Traceback" not in cap.err
        return [ln for ln in cap.err.splitlines() if ln.strip()][-1]

    return run
