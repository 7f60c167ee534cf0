"""A training stage reports its optimizer steps and latest loss on a rich progress bar."""

from __future__ import annotations

from io import StringIO

from rich.console import Console
from rich.progress import Progress

from mctsep.train.progress import ProgressCallback
from mctsep.train.sft import train_sft
from tests.train.conftest import sft_rows, tiny_config


def test_sft_steps_and_loss_reach_the_bar(base_model, tmp_path) -> None:
    bars = Progress(console=Console(file=StringIO()))
    result = train_sft(base_model, sft_rows(), tmp_path / "sft", tiny_config(max_steps=3),
                       callbacks=[ProgressCallback(bars, "phase 1: SFT")])
    (task,) = bars.tasks
    assert (task.total, task.completed) == (3, 3)
    assert task.description == f"phase 1: SFT (loss {result.losses[-1]:.3f})"
