"""SFT speed and loss in float32 and bfloat16 on the same expert rows, side by side.

    ALFWORLD_DATA=... python benchmarks/train_speed.py [--rows 16] [--steps 4]

Rows: expert walkthroughs of ALFWorld train games, replayed on the engine and rendered as
``{"messages"}`` rows (``policy.list_candidates: false``, as configs/alfworld_cpu.yaml trains).
Both runs train a fresh LoRA on the default model (SmolLM2-135M) with the same seed, batch 1,
``--steps`` optimizer steps of ``--rows / --steps`` rows each; "bfloat16" loads the weights in
bf16 and trains under bf16 autocast (TrainConfig.dtype), which a CPU with AMX runs in hardware.
Afterwards both adapters score the same held-out expert rows in float32 (loss on the actions),
so the table shows what the faster precision costs in what was learnt. Prints one table.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig, TrainConfig
from mctsep.core.sampling import stratified
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.policy.backends.hf.loading import load_model
from mctsep.train.datasets import sft_rows
from mctsep.train.expert import expert_trajectories
from mctsep.train.sft import tokenize_conversation, train_sft


def action_loss(adapter: Path, rows: list[dict]) -> float:
    """Mean token NLL of the assistant turns of ``rows`` under base + adapter, in float32."""
    loaded = load_model(adapter=adapter, dtype="float32")
    total, count = 0.0, 0
    for row in rows:
        enc = tokenize_conversation(loaded.tokenizer, row["messages"])
        ids = torch.tensor([enc["input_ids"]])
        labels = torch.tensor(enc["labels"][1:])
        with torch.inference_mode():
            logp = loaded.model(input_ids=ids).logits[0, :-1].float().log_softmax(-1)
        mask = labels != -100
        total -= float(logp[mask].gather(1, labels[mask][:, None]).sum())
        count += int(mask.sum())
    return total / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=16)
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--heldout", type=int, default=6)
    args = parser.parse_args()
    console = Console()
    policy = PolicyConfig(list_candidates=False)
    with console.status("replaying expert walkthroughs"):
        tasks = stratified(AlfworldTasks().tasks("train"), args.rows + args.heldout, seed=0)
        rows = sft_rows(expert_trajectories(AlfworldEnv(max_steps=1000), tasks), policy)
    train, heldout = rows[: args.rows], rows[args.rows :]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for dtype in ("float32", "bfloat16"):
            cfg = TrainConfig(dtype=dtype, learning_rate=4e-4, lr_scheduler="constant",
                              epochs=1.0, max_steps=args.steps,
                              grad_accum=max(1, len(train) // args.steps),
                              gradient_checkpointing=False)
            with console.status(f"SFT in {dtype}"):
                start = time.perf_counter()
                result = train_sft(None, train, Path(tmp) / dtype, cfg)
                seconds = time.perf_counter() - start
            with console.status(f"held-out loss of the {dtype} adapter"):
                results[dtype] = (seconds, result.losses, action_loss(result.adapter, heldout))
    tokens = sum(len(str(r["messages"])) for r in train) // 4
    table = Table(title=f"SFT of SmolLM2-135M + LoRA r16 on {len(train)} ALFWorld expert rows "
                        f"(~{tokens} tokens), {args.steps} steps, {torch.get_num_threads()} "
                        f"threads; held-out loss on {len(heldout)} rows")
    for col in ("dtype", "wall s", "s / row", "x vs float32", "first -> last train loss",
                "held-out action loss"):
        table.add_column(col, justify="left" if col == "dtype" else "right")
    base = results["float32"][0]
    for dtype, (seconds, losses, held) in results.items():
        table.add_row(dtype, f"{seconds:.0f}", f"{seconds / len(train):.2f}",
                      f"{base / seconds:.2f}", f"{losses[0]:.3f} -> {losses[-1]:.3f}",
                      f"{held:.3f}")
    print_table(console, table, machine=True)


if __name__ == "__main__":
    main()
