"""The library's log messages reach the terminal as the plain lines it used to print."""

from __future__ import annotations

import logging

import pytest

from dexgrip.cli._common import configure_logging


def test_library_warnings_are_plain_lines_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    configure_logging()
    configure_logging()  # once is enough: no second handler
    logging.getLogger("dexgrip.training.pipeline").warning("dexgrip: %s", "a message")
    captured = capsys.readouterr()
    assert captured.err == "dexgrip: a message\n" and captured.out == ""
