"""Policy scoring speed on a real ALFWorld trajectory: naive vs shared prefix vs incremental.

    ALFWORLD_DATA=... python benchmarks/policy_speed.py [--steps 20] [--naive-every 4]

The trajectory: a Pick-2&Place game of valid_seen (the longest expert plans), walked for
``--steps`` steps; when the expert plan is shorter, it is preceded by exploration (going to,
opening and closing receptacles the plan does not use), so the plan still solves the game and
every step has the game's real 20-40 admissible commands. At every step the default model
(SmolLM2-135M-Instruct, float32, CPU; the default path also in bfloat16) scores all admissible
commands:

    naive          one full forward per candidate over prompt + candidate, no cache. Measured on
                   every ``--naive-every``-th step for ``--naive-candidates`` candidates and scaled
                   to the step's candidate count (its cost is exactly linear in candidates).
    shared prefix  one prefill of the prompt + one forward for all candidates, cache cleared
                   before every call; candidate layout "batched" (cache repeated along the batch)
                   or "packed" (one row, tree-attention mask; the default).
    incremental    the same, walking the trajectory with the prefix cache kept: each step
                   prefills only its new tokens.

Times are medians over steps (per step the faster of two runs, naive: one run), so a stall of a
busy machine does not count as a method's cost. "max |d score|" is the largest difference of a
candidate's length-normalised log-likelihood from the naive one on the steps where naive ran.
Prints one table.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.core.state import State
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
from mctsep.policy.backends.hf.loading import load_model
from mctsep.policy.backends.hf.policy import HFPolicy


@dataclass
class Record:
    state: State
    candidates: list[str]
    action: str


@dataclass
class Row:
    name: str
    seconds: list[float]
    prefilled: list[int]
    scored: list[int]
    max_diff: float | None = None


def trajectory(env: AlfworldEnv, tasks: AlfworldTasks, split: str, steps: int) -> list[Record]:
    """``steps`` (state, admissible commands, action) records ending in a solved game."""
    best = None
    for task in [t for t in tasks.tasks(split) if t.task_type == "Pick-2&Place"][:8]:
        env.reset(task)
        plan = env.expert() or []
        if best is None or len(plan) > len(best[1]):
            best = (task, plan)
    assert best is not None, f"no Pick-2&Place game in {split}"
    task, plan = best
    state = State(task.goal, env.reset(task))
    records: list[Record] = []

    def walk(action: str) -> None:
        nonlocal state
        candidates = env.actions()
        assert action in candidates, f"{action!r} not admissible"
        records.append(Record(state, candidates, action))
        state = state.child(action, env.step(action).observation)

    explore = max(0, steps - len(plan))
    used = {a.removeprefix("go to ") for a in plan if a.startswith("go to ")}
    places = [a for a in env.actions() if a.startswith("go to ") and a[6:] not in used]
    for go in places:
        if len(records) >= explore:
            break
        walk(go)
        place = go.removeprefix("go to ")
        if len(records) + 2 <= explore and f"open {place}" in env.actions():
            walk(f"open {place}")
            walk(f"close {place}")
    for action in plan:
        if len(records) >= steps:
            break
        walk(action)
    return records[:steps]


def naive_scores(
    policy: HFPolicy, state: State, candidates: list[str], scored: list[str]
) -> list[float]:
    """Scores of ``scored`` (a subset) in the prompt that lists all ``candidates``."""
    prompt = policy.renderer.prompt_ids(state, candidates)
    scores = []
    for candidate in scored:
        cont = policy.renderer.continuation_ids(candidate)
        with torch.inference_mode():
            logits = policy.model(torch.tensor([prompt + cont]), use_cache=False).logits[0]
        logp = logits.float().log_softmax(-1)
        total = sum(float(logp[len(prompt) - 1 + j, t]) for j, t in enumerate(cont))
        scores.append(total / len(cont))
    return scores


def run_policy(
    policy: HFPolicy, records: list[Record], keep_cache: bool, reference: dict[int, list[float]]
) -> tuple[list[float], list[int], list[int], float]:
    seconds, prefilled, scored, diff = [], [], [], 0.0
    for i, record in enumerate(records):
        if not keep_cache:
            policy.reset_cache()
        before = policy.stats.as_dict()
        t0 = time.perf_counter()
        scores = policy.scores(record.state, record.candidates)
        seconds.append(time.perf_counter() - t0)
        prefilled.append(policy.stats.tokens_prefilled - before["tokens_prefilled"])
        scored.append(policy.stats.tokens_scored - before["tokens_scored"])
        if i in reference:
            ref = reference[i]
            diff = max(diff, max(abs(a - b) for a, b in zip(scores, ref, strict=False)))
    return seconds, prefilled, scored, diff


def same_choices(a: HFPolicy, b: HFPolicy, records: list[Record]) -> int:
    """Steps where both policies rank the same candidate first."""
    def best(policy: HFPolicy, record: Record) -> int:
        scores = policy.scores(record.state, record.candidates)
        return max(range(len(scores)), key=scores.__getitem__)

    return sum(best(a, record) == best(b, record) for record in records)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--naive-every", type=int, default=4)
    parser.add_argument("--naive-candidates", type=int, default=3)
    args = parser.parse_args()
    console = Console(width=150)

    with console.status("building the trajectory"):
        records = trajectory(AlfworldEnv(max_steps=1000), AlfworldTasks(), args.split, args.steps)
    with console.status("loading the default model"):
        loaded = load_model()

    def policy(scoring: str) -> HFPolicy:
        return HFPolicy(loaded.model, loaded.tokenizer, scoring=scoring)

    warm = policy("packed")
    warm.scores(records[0].state, records[0].candidates)  # first-call allocations, lazy init

    rows: list[Row] = []
    reference: dict[int, list[float]] = {}
    naive_s, naive_tokens = [], []
    probe = policy("packed")
    with console.status("naive"):
        for i in range(0, len(records), args.naive_every):
            record = records[i]
            subset = record.candidates[: args.naive_candidates]
            t0 = time.perf_counter()
            reference[i] = naive_scores(probe, record.state, record.candidates, subset)
            per_candidate = (time.perf_counter() - t0) / len(subset)
            naive_s.append(per_candidate * len(record.candidates))
            prompt = len(probe.renderer.prompt_ids(record.state, record.candidates))
            naive_tokens.append(
                sum(prompt + len(probe.renderer.continuation_ids(c)) for c in record.candidates)
            )
    rows.append(Row("naive (1 forward / candidate)", naive_s, naive_tokens, [0]))

    def best_of_two(name: str, make: Callable[[], HFPolicy], keep: bool) -> Row:
        with console.status(name):
            runs = [run_policy(make(), records, keep, reference) for _ in range(2)]
        # Per step, the faster of two runs: a busy machine's stalls are not the method's cost.
        seconds = [min(pair) for pair in zip(runs[0][0], runs[1][0], strict=True)]
        _, prefilled, scored, diff = runs[0]
        return Row(name, seconds, prefilled, scored, diff)

    for name, scoring, keep in (
        ("shared prefix, batched", "batched", False),
        ("shared prefix, packed", "packed", False),
        ("incremental, batched", "batched", True),
        ("incremental, packed (default)", "packed", True),
    ):
        rows.append(best_of_two(name, lambda scoring=scoring: policy(scoring), keep))

    # The default path again in bfloat16: on a CPU with AMX (or a GPU) the matmuls run in bf16
    # hardware; max |d score| is then measured against the float32 naive scores.
    with console.status("loading the default model in bfloat16"):
        half = load_model(dtype="bfloat16")

    def bf16() -> HFPolicy:  # a fresh one per run: the prefix cache lives in the policy
        return HFPolicy(half.model, half.tokenizer, scoring="packed")

    bf16().scores(records[0].state, records[0].candidates)  # first-call allocations
    rows.append(best_of_two("incremental, packed, bfloat16", bf16, True))
    agree = same_choices(policy("packed"), bf16(), records)

    naive_steps = sorted(reference)  # ratios vs naive compare the same steps
    naive_median = statistics.median(rows[0].seconds)
    shared = {r.name.split(", ")[1].split(" ")[0]: statistics.median(r.seconds) for r in rows[1:3]}
    prompt_lens = [len(warm.renderer.prompt_ids(r.state, r.candidates)) for r in records]
    table = Table(
        title=(
            f"Policy scoring, SmolLM2-135M CPU ({torch.get_num_threads()} threads; fp32 "
            "unless named): "
            f"{len(records)} ALFWorld steps, {min(len(r.candidates) for r in records)}-"
            f"{max(len(r.candidates) for r in records)} candidates, prompts "
            f"{min(prompt_lens)}-{max(prompt_lens)} tokens"
        )
    )
    for column in (
        "method",
        "median s / step",
        "mean prefilled tok/call",
        "mean scored tok/call",
        "x vs naive",
        "x vs shared prefix",
        "max |d score|",
    ):
        table.add_column(column, justify="left" if column == "method" else "right")
    for row in rows:
        median = statistics.median(row.seconds)
        layout = "batched" if "batched" in row.name else "packed"
        vs_shared = f"{shared[layout] / median:.1f}" if row.name.startswith("incremental") else ""
        table.add_row(
            row.name,
            f"{median:.2f}",
            f"{statistics.mean(row.prefilled):.0f}",
            f"{statistics.mean(row.scored):.0f}" if row.scored != [0] else "",
            f"{naive_median / statistics.median(row.seconds[i] for i in naive_steps):.1f}"
            if row is not rows[0]
            else "1.0",
            vs_shared,
            "" if row.max_diff is None else f"{row.max_diff:.1e}",
        )
    print_table(console, table, machine=True)
    console.print(
        f"bfloat16 picks the same best candidate as float32 on {agree}/{len(records)} steps"
    )
    console.print(
        f"naive: {len(rows[0].seconds)} of {len(records)} steps, "
        f"{args.naive_candidates} candidates each, scaled to all candidates; "
        "shared prefix: cache cleared before each call"
    )


if __name__ == "__main__":
    main()
