"""Which score ranks the expert's action higher: the mean or the summed token log-probability?

    ALFWORLD_DATA=... python benchmarks/prior_scoring.py [--config configs/alfworld_cpu.yaml]
        [--adapter RUN/iter_0/adapter] [--states 300] [--out FILE.json]

pi(a|s) is a softmax over the admissible actions of a per-action score (``policy.action_score``):
``mean`` (length-normalised, the default so far) or ``sum`` (the action's log-probability, what
SFT and DPO optimise; issue #16 asks which the prior should be). On real valid_seen states (the
expert walkthroughs of a stratified sample of tasks, replayed on the engine, every state of each
until ``--states`` are collected), one forward per state gives both scores of every admissible
action (``HFPolicy.action_logprobs``); the table gives, for the base model and, with
``--adapter``, for the model after expert SFT: the expert action's mean rank under each score
(1 = the top), how often it is the top, and its mean prior probability. The prompt settings
(candidate list, history window, dtype) are the config's. One table; ``--out`` writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import track
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import RunConfig, load_yaml
from mctsep.core.sampling import stratified
from mctsep.core.state import State
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks


@dataclass
class Decision:
    state: State
    candidates: list[str]
    expert: str


def decisions(split: str, wanted: int, exclude: tuple[str, ...]) -> list[Decision]:
    """Every state of replayed expert walkthroughs, task after task, until ``wanted``."""
    env = AlfworldEnv(max_steps=10_000)
    every = AlfworldTasks().tasks(split)
    # round-robin over task types (stratified returns a split it would take whole unshuffled)
    tasks = stratified(every, len(every) - 1, "prior_scoring")
    out: list[Decision] = []
    for task in tasks:
        observation = env.reset(task)
        state = State(task.goal, observation, ())
        for action in env.expert() or []:
            candidates = [a for a in env.actions() if a not in exclude]
            if action in candidates and len(candidates) > 1:
                out.append(Decision(state, candidates, action))
            step = env.step(action)
            state = state.child(action, step.observation)
            if step.done or len(out) >= wanted:
                break
        if len(out) >= wanted:
            break
    return out


def rank(scores: list[float], index: int) -> int:
    """1 + how many actions score strictly higher (ties count in the expert's favour)."""
    return 1 + sum(s > scores[index] for s in scores)


def softmax_at(scores: list[float], index: int) -> float:
    top = max(scores)
    weights = [math.exp(s - top) for s in scores]
    return weights[index] / sum(weights)


def measure(policy, found: list[Decision], label: str) -> dict[str, dict[str, float]]:
    ranks: dict[str, list[int]] = {"mean": [], "sum": []}
    probs: dict[str, list[float]] = {"mean": [], "sum": []}
    for d in track(found, description=f"scoring {label}", console=Console(stderr=True)):
        pairs = policy.action_logprobs(d.state, d.candidates)
        i = d.candidates.index(d.expert)
        for name, scores in (("mean", [t / n for t, n in pairs]), ("sum", [t for t, _ in pairs])):
            ranks[name].append(rank(scores, i))
            probs[name].append(softmax_at(scores, i))
    return {name: {"mean_rank": statistics.fmean(ranks[name]),
                   "top1": statistics.fmean(r == 1 for r in ranks[name]),
                   "mean_prior": statistics.fmean(probs[name])} for name in ranks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=Path("configs/alfworld_cpu.yaml"))
    parser.add_argument("--adapter", type=Path, default=None)
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--states", type=int, default=300)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--dtype", default=None, help="override policy.dtype (bfloat16 is slow "
                        "on CPUs without AMX-BF16 / AVX512-BF16: issue #17)")
    args = parser.parse_args()

    from mctsep.policy.factory import make_policy

    cfg = load_yaml(args.config, RunConfig)
    if args.dtype:
        cfg = cfg.model_copy(update={"policy": cfg.policy.model_copy(update={"dtype": args.dtype})})
    found = decisions(args.split, args.states, tuple(cfg.search.exclude_actions))
    candidates = statistics.fmean(len(d.candidates) for d in found)
    models = [("base model", None)] + ([("after expert SFT", args.adapter)] if args.adapter
                                       else [])
    results = {}
    for label, adapter in models:
        policy = make_policy(cfg.policy.model_copy(
            update={"adapter": str(adapter) if adapter else None}))
        results[label] = measure(policy, found, label)
        del policy
    table = Table(title=f"expert action under the prior: {len(found)} {args.split} states, "
                        f"{candidates:.1f} admissible actions on average (1 = top)")
    for col in ("model", "score", "mean rank", "top-1", "mean pi(expert)"):
        table.add_column(col, justify="left" if col in ("model", "score") else "right")
    for label, by_score in results.items():
        for name, r in by_score.items():
            table.add_row(label, name, f"{r['mean_rank']:.2f}", f"{r['top1']:.3f}",
                          f"{r['mean_prior']:.3f}")
    print_table(Console(), table, machine=True)
    if args.out:
        args.out.write_text(json.dumps({"split": args.split, "states": len(found),
                                        "mean_candidates": candidates, "config": str(args.config),
                                        "adapter": str(args.adapter) if args.adapter else None,
                                        "dtype": cfg.policy.dtype,
                                        "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
