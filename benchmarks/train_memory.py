"""What a process holds after an SFT stage, and what core/memory.py gives back, side by side.

    ALFWORLD_DATA=... python benchmarks/train_memory.py [--rows 8] [--steps 2]

Trains a fresh LoRA on the default model (SmolLM2-135M) on ``--rows`` ALFWorld expert
walkthroughs (as benchmarks/train_speed.py renders them), then reads this process's resident
size after ``train_sft`` returns, after ``gc.collect()``, and after ``release_memory()`` (glibc's
malloc_trim), which the pipeline calls after every training stage. Why it matters: evaluation
workers beside a process that trained need the memory it no longer uses. Prints one table.
"""

from __future__ import annotations

import argparse
import gc
import resource
import tempfile
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig, TrainConfig
from mctsep.core.memory import release_memory, resident_gb
from mctsep.core.sampling import stratified
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.train.datasets import sft_rows
from mctsep.train.expert import expert_trajectories
from mctsep.train.sft import train_sft


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=8)
    parser.add_argument("--steps", type=int, default=2)
    args = parser.parse_args()
    console = Console()
    with console.status("replaying expert walkthroughs"):
        tasks = stratified(AlfworldTasks().tasks("train"), args.rows, seed=0)
        rows = sft_rows(expert_trajectories(AlfworldEnv(max_steps=1000), tasks),
                        PolicyConfig(list_candidates=False))
    seen = [("before training (rows in memory)", resident_gb())]
    cfg = TrainConfig(max_steps=args.steps, grad_accum=max(1, len(rows) // args.steps),
                      gradient_checkpointing=False)
    with tempfile.TemporaryDirectory() as tmp, console.status("SFT"):
        train_sft(None, rows, Path(tmp) / "adapter", cfg)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # kB on Linux
    seen += [("peak while training", peak), ("after train_sft returns", resident_gb())]
    gc.collect()
    seen.append(("after gc.collect()", resident_gb()))
    trimmed = release_memory()
    seen.append(("after release_memory() (malloc_trim)" if trimmed
                 else "after release_memory() (no malloc_trim here)", resident_gb()))
    table = Table(title=f"Resident memory around SFT of SmolLM2-135M + LoRA r16 on {len(rows)} "
                        f"ALFWorld expert rows, {args.steps} steps, {torch.get_num_threads()} "
                        "threads")
    table.add_column("when")
    table.add_column("resident GB", justify="right")
    table.add_column("x of after training", justify="right")
    after = seen[2][1] or 1.0
    for when, gb in seen:
        table.add_row(when, "-" if gb is None else f"{gb:.2f}",
                      "-" if gb is None else f"{gb / after:.2f}")
    print_table(console, table, machine=True)


if __name__ == "__main__":
    main()
