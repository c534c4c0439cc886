"""The library's log messages reach the terminal as the plain lines it used to print."""

from __future__ import annotations

import logging

import pytest

from dexgrip.cli._common import configure_logging
from dexgrip.cli.main import main


def test_library_warnings_are_plain_lines_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    configure_logging()
    configure_logging()  # once is enough: no second handler
    logging.getLogger("dexgrip.training.pipeline").warning("dexgrip: %s", "a message")
    captured = capsys.readouterr()
    assert captured.err == "dexgrip: a message\n" and captured.out == ""


def test_every_command_shows_the_library_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    """``main`` sets the handler up for any command: a library warning is one plain line on
    stderr, and it does not also reach handlers on the root logger (no double printing)."""

    class Collect(logging.Handler):
        def __init__(self) -> None:
            super().__init__()
            self.records: list[logging.LogRecord] = []

        def emit(self, record: logging.LogRecord) -> None:
            self.records.append(record)

    log = logging.getLogger("dexgrip")
    for handler in list(log.handlers):
        log.removeHandler(handler)  # as in a fresh process
    log.setLevel(logging.NOTSET)
    log.propagate = True
    root = Collect()
    logging.getLogger().addHandler(root)
    try:
        assert main(["hw", "fault-table"]) == 0
        capsys.readouterr()
        logging.getLogger("dexgrip.training.pipeline").warning("a warning")
        logging.getLogger("dexgrip.training.pipeline").info("not shown")
    finally:
        logging.getLogger().removeHandler(root)
    assert capsys.readouterr().err == "a warning\n"
    assert root.records == []
