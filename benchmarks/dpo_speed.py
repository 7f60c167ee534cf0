"""DPO with each pair's prompt run once (train.dpo_shared_prompt) against TRL's two full rows.

    python benchmarks/dpo_speed.py [--rows FILE] [--pairs 4]

Rows: the first ``--pairs`` DPO pairs a WebShop search wrote (default: the first CPU run's
``results/2026-12-19-webshop-cpu/run/iter_1/dpo_train.jsonl.gz``); prompts are whole
trajectories so far, ~3,000 tokens, and completions one action. Both runs train a fresh LoRA on
the default model (SmolLM2-135M, float32) with the same seed, batch 1, one optimizer step a
pair, the reference log-probs precomputed, as configs/webshop_cpu.yaml trains; the table gives
each run's wall time (model loading included), the speed-up, and how far the two adapters and
losses are apart. Prints one table.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table
from safetensors.torch import load_file

from mctsep.cli.tables import print_table
from mctsep.config import TrainConfig
from mctsep.train.datasets import read_jsonl
from mctsep.train.dpo import train_dpo

ROWS = Path("results/2026-12-19-webshop-cpu/run/iter_1/dpo_train.jsonl.gz")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=Path, default=ROWS)
    parser.add_argument("--pairs", type=int, default=4)
    args = parser.parse_args()
    console = Console()
    rows = read_jsonl(args.rows)[: args.pairs]
    results: dict[bool, tuple[float, list[float], dict[str, torch.Tensor]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for shared in (True, False):
            cfg = TrainConfig(dtype="float32", learning_rate=1e-4, lr_scheduler="constant",
                              max_steps=len(rows), batch_size=1, grad_accum=1, max_length=4096,
                              precompute_reference=True, gradient_checkpointing=False,
                              dpo_shared_prompt=shared, checkpoint_steps=None)
            with console.status(f"DPO, shared prompt {shared}"):
                start = time.perf_counter()
                result = train_dpo(None, rows, Path(tmp) / str(shared), cfg)
                seconds = time.perf_counter() - start
            weights = load_file(result.adapter / "adapter_model.safetensors")
            results[shared] = (seconds, result.losses, weights)
    tokens = sum(len(str(r["prompt"])) for r in rows) // (4 * len(rows))
    table = Table(title=f"DPO of SmolLM2-135M + LoRA r16 on {len(rows)} WebShop pairs "
                        f"(~{tokens} prompt tokens each), batch 1, reference precomputed, "
                        f"{torch.get_num_threads()} threads")
    for col in ("prompt", "wall s", "s / pair", "x vs two rows", "losses",
                "max |weight diff|"):
        table.add_column(col, justify="left" if col == "prompt" else "right")
    plain_s, _, plain_w = results[False]
    for shared, (seconds, losses, weights) in results.items():
        diff = max((weights[k].float() - plain_w[k].float()).abs().max().item() for k in plain_w)
        table.add_row("once a pair (shared)" if shared else "twice (TRL's rows)",
                      f"{seconds:.0f}", f"{seconds / len(rows):.1f}", f"{plain_s / seconds:.2f}",
                      " ".join(f"{x:.4f}" for x in losses), f"{diff:.1e}")
    print_table(console, table, machine=True)


if __name__ == "__main__":
    main()
