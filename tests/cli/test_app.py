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
