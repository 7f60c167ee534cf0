"""How ``mctsep`` ends: SIGTERM unwinds a command as Ctrl-C does (every ``finally`` runs)."""

from __future__ import annotations

import importlib
import os
import signal
import time

import pytest

from mctsep.cli.app import main

app_module = importlib.import_module("mctsep.cli.app")  # the module: mctsep.cli.app is the Typer


def test_sigterm_unwinds_the_command_and_exits_143(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    unwound: list[str] = []

    def long_command(**_kwargs: object) -> int:
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` from outside
            time.sleep(5)
            return 0
        finally:
            unwound.append("finally ran")  # a stage records its wall time here

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(app_module, "app", long_command)
    assert main([]) == 143
    assert unwound == ["finally ran"]
    assert "terminated" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's handler is back


def test_help_reflows_each_docstring_paragraph_to_the_width(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Docstrings break at ~100 columns; help printed at 80 (a pipe, a log) must not keep those
    breaks, which left every other line half empty."""
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    after = [line.strip() for line in text.split("With --resume")[1].splitlines()]
    lines = after[:after.index("")]  # the paragraph, up to the blank line after it
    assert len(lines) >= 3
    # every line but a paragraph's last is filled to near the width
    assert all(len(line) > 60 for line in lines[:-1]), lines
