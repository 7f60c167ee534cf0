"""Search throughput on one GPU: tasks per hour at the paper's budget, SmolLM2 or the 8B shape.

    python benchmarks/gpu_speed.py --arch smollm2 [--tasks 4] [--max-moves 50] [--batch 1]
    python benchmarks/gpu_speed.py --arch llama-8b [--layers 32]

Issue #17's GPU row. No weights are downloaded: ``smollm2`` is the default model, ``llama-8b``
a randomly initialised model of Llama-3.1-8B's architecture (hidden 4096, 32 layers, 32 heads,
8 KV heads, MLP 14336) built from a config here, in bfloat16, with SmolLM2's tokenizer (so its
vocabulary is 49,152 rather than 128,256: the embedding and LM head are smaller, every other
matrix is the 8B one). A random model's decisions are meaningless, so this measures speed only:
the trees it builds are as deep and wide as any (the budget fixes them), not as a trained
model's. Tasks are the embedded generated games (``--env generated``: no data to carry to the
device machine). ``--batch K`` searches K trees in lockstep (``search.lockstep``), the lever
built for a GPU. Prints the device, seconds per task, tasks per hour, model calls and tokens.
"""

from __future__ import annotations

import argparse
import time

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig, search_preset
from mctsep.core.sampling import stratified
from mctsep.envs.registry import make_env, task_source
from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.search.lockstep import search_lockstep
from mctsep.search.mcts import MCTS

LLAMA_8B = {"hidden_size": 4096, "intermediate_size": 14336, "num_attention_heads": 32,
            "num_key_value_heads": 8, "max_position_embeddings": 8192, "rope_theta": 500000.0,
            "rms_norm_eps": 1e-5}


def eight_b_policy(device: str, layers: int) -> HFPolicy:
    """A random Llama-3.1-8B-shaped model (``layers`` of its 32) behind the HF backend."""
    from transformers import AutoTokenizer, LlamaConfig, LlamaForCausalLM

    from mctsep.policy.backends.hf.loading import resolve_model_path

    tokenizer = AutoTokenizer.from_pretrained(resolve_model_path(None), local_files_only=True)
    config = LlamaConfig(vocab_size=len(tokenizer), num_hidden_layers=layers,
                         attn_implementation="sdpa", **LLAMA_8B)
    torch.manual_seed(0)
    with torch.device(device):
        model = LlamaForCausalLM(config).to(torch.bfloat16).eval()
    return HFPolicy(model, tokenizer, list_candidates=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", choices=["smollm2", "llama-8b"], default="smollm2")
    parser.add_argument("--layers", type=int, default=32, help="llama-8b: layers of its 32")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--env", default="generated")
    parser.add_argument("--tasks", type=int, default=4)
    parser.add_argument("--max-moves", type=int, default=50)
    parser.add_argument("--batch", type=int, default=1, help="trees in lockstep")
    args = parser.parse_args()
    console = Console()
    with console.status(f"building {args.arch} on {args.device}"):
        if args.arch == "llama-8b":
            policy = eight_b_policy(args.device, args.layers)
        else:
            policy = HFPolicy.from_config(PolicyConfig(device=args.device, dtype="auto",
                                                       list_candidates=False))
    cfg = search_preset("paper", max_moves=args.max_moves)
    tasks = stratified(task_source(args.env, None).tasks("train"), args.tasks, "gpu_speed")
    start = time.perf_counter()
    if args.batch > 1:
        slots = [MCTS(make_env(args.env, max_steps=args.max_moves), policy, cfg)
                 for _ in range(args.batch)]
        search_lockstep(slots, tasks, policy, lambda task, tree: None)
    else:
        for task in tasks:
            policy.reset_cache()
            MCTS(make_env(args.env, max_steps=args.max_moves), policy, cfg).search(task)
    if args.device.startswith("cuda"):
        torch.cuda.synchronize()
    seconds = time.perf_counter() - start
    s = policy.stats
    n = len(tasks)
    params = sum(p.numel() for p in policy.model.parameters())
    table = Table(title=f"MCTS (paper, {args.max_moves} moves) on {n} {args.env} train games, "
                        f"{args.arch} ({params / 1e9:.2f}B parameters, {policy.dtype}), "
                        f"batch {args.batch}, {args.device}")
    for col in ("seconds / task", "tasks / hour", "model calls / task", "s / model call",
                "tokens / task", "peak GPU memory (GB)"):
        table.add_column(col, justify="right")
    peak = (torch.cuda.max_memory_allocated() / 2**30 if args.device.startswith("cuda")
            else float("nan"))
    table.add_row(f"{seconds / n:.1f}", f"{3600 * n / seconds:.1f}", f"{s.calls / n:.0f}",
                  f"{seconds / max(s.calls, 1):.3f}",
                  f"{(s.tokens_prefilled + s.tokens_scored) / n:.0f}", f"{peak:.1f}")
    print_table(console, table, machine=True)
    if args.device.startswith("cuda"):
        console.print(f"GPU: {torch.cuda.get_device_name()}", highlight=False)


if __name__ == "__main__":
    main()
