"""Selective state representation against the full frame history: one model, one episode.

    python benchmarks/state_representation.py [--tiny | --model DIR] [--device auto]
        [--task ID] [--steps 5,10,20] [--repeats 3] [--threads N] [--out FILE.json]

The paper's selective representation (section 3.3; ``policy.multimodal``) shows the VLM only
the current frame o_t, earlier observations as their text and the note tau_i written with each
action; ``policy.state_representation: full`` keeps every frame as an image. The question is
what keeping the frames costs as an episode grows: the paper's claim is that the selective
prompt grows by text, not by images.

One BabyAI visual episode (``--env babyai --mode visual``, 224 x 224 frames) is played along a
fixed action sequence, the bot's plan (padded deterministically if shorter than the largest
step: the plan without its last, winning action, then ``turn left`` repeated), so both
representations see exactly the same states. The notes in those states are the environment's
own description of each observation (what the expert "saw", ``train.expert.seen_note``, as in
D_expert's rows), not the policy's: a policy's own notes would differ between the two
representations and so would the states. By default the task is the first test task of Open or
PutNextLocal whose plan is longer than the largest step (``--task`` picks another). The system
turn is BabyAI's visual JSON prompt, the one ``mctsep run`` gives a vlm policy there.

At each step t of ``--steps`` (the state after t actions), for each representation, one policy
call: the prior over the admissible actions there, which includes describe (the note tau_{t+1},
greedy, up to ``--note-tokens``) and the scoring of every candidate on top of it. Each measured
call gets a fresh VLMPolicy on the loaded weights (empty prefix cache, notes and image
encodings), so every call starts cold and the numbers compare; one unmeasured call per
representation warms the process first. The representations take turns within each repeat, so
a load that comes and goes on the machine falls on both alike. Columns:

- prompt tokens: length of the prompt the prior is asked with, image placeholders expanded:
  the state's conversation, its candidates listed, the reply opened (``renderer.prompt(state,
  candidates, reply=True)``); the note describe writes into the reply is the model's output
  (the JSON has its length, and each call's forwards and tokens prefilled / generated), left
  out so that the column depends on the state and the representation alone;
- images: how many frames that prompt holds;
- peak MB: the call's peak memory above what was in use just before it (the weights and
  everything else already resident excluded). On CUDA: ``torch.cuda.max_memory_allocated`` after
  ``reset_peak_memory_stats``, minus ``memory_allocated`` before (tensors only). On CPU: the
  process's resident set (RSS), whose high-water mark Linux resets on request
  (``/proc/self/clear_refs``: 5), read from ``VmHWM`` after the call, minus ``VmRSS`` before it;
  freed heap memory is handed back first (glibc ``malloc_trim``), so an earlier call's arena does
  not hide this call's. Where the mark cannot be reset, ``getrusage``'s ``ru_maxrss`` (a
  lifetime maximum) is the fallback and only shows growth past every earlier call. RSS counts
  whole pages and allocator slack, so small figures are coarse;
- s / call: wall seconds of the call, the median over ``--repeats`` (memory: the median too).
  On a CPU that other work keeps busy, pass ``--threads 1``: with two threads each parallel
  region waits for a thread the scheduler has lent elsewhere, and the tiny model's calls, made
  of many small ops, then measure those waits (several times the compute) rather than the work.

Each step gets a ratio row, full / selective. Under the table, the tokens each call's describe
generated: the two representations' notes differ (their prompts do), and a note that closes
early makes its call faster for a reason other than the representation.

``--tiny`` (the default) is the tiny random Qwen2-VL of tests/tiny_vlm.py, built into a
temporary folder (two text layers of width 32, a one-block vision tower, 16 image tokens per
frame): its prompt tokens and image counts are what any Qwen2-VL with that processor gets (a
real Qwen2-VL's processor gives a 224 x 224 frame 64), but its memory and timings show the
mechanism, not a real model's costs, which need a real VLM (``--model``, e.g.
Qwen2-VL-2B-Instruct) on a GPU.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import gc
import json
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.config import PolicyConfig
from mctsep.core.machine import describe
from mctsep.core.state import State
from mctsep.core.types import Task
from mctsep.envs.babyai import BabyAIEnv, BabyAITasks
from mctsep.envs.babyai.prompt import VISUAL_JSON_SYSTEM_PROMPT
from mctsep.envs.babyai.tasks import parse_task_id
from mctsep.policy.backends.vlm.policy import VLMPolicy
from mctsep.policy.multimodal import REPRESENTATIONS
from mctsep.search.frames import first_frame
from mctsep.train.expert import seen_note

LEVELS = ("PutNextLocal", "Open")  # long plans: put next to / open a door in another room
PAD_ACTION = "turn left"  # always admissible; never completes a put-next or an open mission
MB = 2**20
WORK = ("forwards", "tokens_prefilled", "tokens_reused", "tokens_scored", "tokens_generated")


@dataclass
class Measure:
    step: int
    representation: str
    prompt_tokens: int
    image_tokens: int
    note_tokens: int
    images: int
    work: dict[str, int]
    candidates: int
    peak_mb: float
    seconds: float
    seconds_all: list[float]
    peak_mb_all: list[float]


# -- the episode ---------------------------------------------------------------------------------


def plan_of(env: BabyAIEnv, task: Task) -> list[str]:
    env.reset(task)
    return list(env.expert() or [])


def pick_task(env: BabyAIEnv, longest: int) -> Task:
    """The first test task of ``LEVELS`` whose plan is longer than ``longest`` steps."""
    for task in BabyAITasks().tasks("test"):
        if task.task_type in LEVELS and len(plan_of(env, task)) > longest:
            return task
    raise SystemExit(f"no test task of {', '.join(LEVELS)} has a plan over {longest} steps: "
                     "pass --task")


def action_sequence(plan: list[str], length: int) -> tuple[list[str], int]:
    """``length`` actions: the plan if it is longer, else the plan without its last (winning)
    action and ``PAD_ACTION`` after it; and how many were padded."""
    if len(plan) > length:
        return plan[:length], 0
    kept = plan[:-1]
    return kept + [PAD_ACTION] * (length - len(kept)), length - len(kept)


def play(env: BabyAIEnv, task: Task, actions: list[str]) -> tuple[list[State], list[list[str]]]:
    """The states after 0 .. len(actions) actions (frames, and the environment's description
    of each observation as the note of the action taken there) and the admissible actions in
    each."""
    observation = env.reset(task)
    state = State(task.goal, observation, frames=(first_frame(env),))
    states, offered = [state], [env.actions()]
    for action in actions:
        note = seen_note(env)
        step = env.step(action)
        if step.done and state.depth + 1 < len(actions):
            raise SystemExit(f"{task.id}: the episode ended at step {state.depth + 1}")
        state = state.child(action, step.observation, step.image, note)
        states.append(state)
        offered.append(env.actions())
    if not offered[-1]:
        raise SystemExit(f"{task.id}: no admissible action after {len(actions)} steps")
    return states, offered


# -- memory --------------------------------------------------------------------------------------


def _status_kb(field: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_rss_peak() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return _status_kb("VmHWM") is not None


def _trim() -> None:
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):  # not glibc: nothing to hand back
        ctypes.CDLL("libc.so.6").malloc_trim(0)


class PeakMemory:
    """The peak memory of what runs inside ``with``, above what was in use when it began, in
    bytes (``used``); ``how`` names the measure (module docstring)."""

    def __init__(self, device: torch.device) -> None:
        self.cuda = device.type == "cuda"
        self.device = device
        self.used = 0
        self.how = ""

    def __enter__(self) -> PeakMemory:
        _trim()
        if self.cuda:
            torch.cuda.synchronize(self.device)
            torch.cuda.reset_peak_memory_stats(self.device)
            self.before = torch.cuda.memory_allocated(self.device)
            self.how = "torch.cuda.max_memory_allocated - memory_allocated before"
        elif _reset_rss_peak():
            self.before = 1024 * (_status_kb("VmRSS") or 0)
            self.how = "VmHWM after (reset by clear_refs) - VmRSS before"
        else:
            self.before = 1024 * resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            self.how = "ru_maxrss after - ru_maxrss before (a lifetime maximum)"
        return self

    def __exit__(self, *exc: object) -> None:
        if self.cuda:
            torch.cuda.synchronize(self.device)
            after = torch.cuda.max_memory_allocated(self.device)
        elif self.how.startswith("VmHWM"):
            after = 1024 * (_status_kb("VmHWM") or 0)
        else:
            after = 1024 * resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        self.used = max(0, after - self.before)


# -- the calls -----------------------------------------------------------------------------------


def fresh_policy(loaded: VLMPolicy, representation: str, note_tokens: int) -> VLMPolicy:
    """A VLMPolicy on the loaded weights with every cache empty."""
    return VLMPolicy(loaded.model, loaded.processor, state_representation=representation,
                     system_prompt=VISUAL_JSON_SYSTEM_PROMPT, note_tokens=note_tokens)


def measure_call(
    loaded: VLMPolicy, representation: str, state: State, candidates: list[str],
    note_tokens: int,
) -> tuple[float, float, dict[str, int], str]:
    """(seconds, peak bytes, prompt sizes, how the memory was measured) of one cold prior."""
    policy = fresh_policy(loaded, representation, note_tokens)
    with PeakMemory(policy.device) as peak:
        start = time.perf_counter()
        policy.prior(state, candidates)
        if peak.cuda:
            torch.cuda.synchronize(policy.device)
        seconds = time.perf_counter() - start
    work = {k: int(getattr(policy.stats, k)) for k in WORK}
    prompt = policy.renderer.prompt(state, candidates, reply=True)
    note = policy.describe(state)  # remembered: no model call
    sizes = {"prompt_tokens": len(prompt), "images": len(prompt.images),
             "image_tokens": sum(len(span.image.ids) for span in prompt.images),
             "note_tokens": len(policy.renderer.reply_ids(note)) - len(
                 policy.renderer.reply_ids(None)), **work}
    return seconds, peak.used, sizes, peak.how


def load(args: argparse.Namespace, folder: Path | None) -> VLMPolicy:
    model = args.model if args.model is not None else folder
    return VLMPolicy.from_config(PolicyConfig(
        backend="vlm", model=str(model), device=args.device, dtype=args.dtype,
        state_representation="selective", note_tokens=args.note_tokens))


def build_tiny(folder: Path) -> Path:
    """tests/tiny_vlm.py's tiny random Qwen2-VL, written to ``folder``."""
    root = str(Path(__file__).resolve().parents[1])
    if root not in sys.path:
        sys.path.insert(0, root)
    from tests.tiny_vlm import build_tiny_vlm

    return build_tiny_vlm(folder)


def run(args: argparse.Namespace, loaded: VLMPolicy, states: list[State],
        offered: list[list[str]], steps: list[int], console: Console) -> tuple[list[Measure], str]:
    for representation in REPRESENTATIONS:  # warm-up, not measured
        measure_call(loaded, representation, states[0], offered[0], args.note_tokens)
    found: dict[tuple[int, str], list[tuple[float, float, dict[str, int]]]] = {}
    how = ""
    for repeat in range(args.repeats):
        for step in steps:
            for representation in REPRESENTATIONS:
                with console.status(f"repeat {repeat + 1}/{args.repeats}: step {step}, "
                                    f"{representation}"):
                    seconds, used, sizes, how = measure_call(
                        loaded, representation, states[step], offered[step], args.note_tokens)
                found.setdefault((step, representation), []).append((seconds, used, sizes))
    out = []
    for (step, representation), calls in found.items():
        sizes = calls[0][2]
        if any(c[2] != sizes for c in calls):  # greedy notes: the same prompt every repeat
            console.print(f"step {step} {representation}: prompts differ between repeats",
                          style="yellow")
        seconds = [c[0] for c in calls]
        peaks = [c[1] / MB for c in calls]
        out.append(Measure(step, representation, sizes["prompt_tokens"], sizes["image_tokens"],
                           sizes["note_tokens"], sizes["images"],
                           {k: sizes[k] for k in WORK}, len(offered[step]),
                           statistics.median(peaks), statistics.median(seconds), seconds, peaks))
    return out, how


def ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}x" if b else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--model", type=Path, default=None,
                       help="a local VLM folder (e.g. Qwen2-VL-2B-Instruct)")
    which.add_argument("--tiny", action="store_true",
                       help="the tiny random Qwen2-VL of tests/tiny_vlm.py (the default)")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--dtype", default="auto",
                        choices=["auto", "float32", "bfloat16", "float16"])
    parser.add_argument("--task", default=None, help="a BabyAI task id (default: see above)")
    parser.add_argument("--steps", default="5,10,20", help="depths to measure, comma separated")
    parser.add_argument("--repeats", type=int, default=3, help="cold calls per cell (median)")
    parser.add_argument("--note-tokens", type=int, default=PolicyConfig().note_tokens,
                        help="describe's budget (policy.note_tokens)")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads (default: torch's); 1 on a CPU shared with other work")
    parser.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = parser.parse_args()
    try:
        steps = sorted({int(s) for s in args.steps.split(",")})
    except ValueError:
        parser.error(f"--steps: comma-separated integers, got {args.steps!r}")
    if not steps or steps[0] < 0:
        parser.error("--steps: depths of 0 or more")
    if args.repeats < 1:
        parser.error("--repeats: at least 1")
    if args.threads is not None:
        if args.threads < 1:
            parser.error("--threads: at least 1")
        torch.set_num_threads(args.threads)
    tiny = args.model is None
    console = Console()

    env = BabyAIEnv(max_steps=max(steps) + 64, mode="visual")
    if args.task is None:
        task = pick_task(env, max(steps))
    else:
        level, seed = parse_task_id(args.task)
        task = BabyAITasks().task(level, seed)
    plan = plan_of(env, task)
    actions, padded = action_sequence(plan, max(steps))
    states, offered = play(env, task, actions)

    with tempfile.TemporaryDirectory(prefix="tiny-vlm-") as tmp:
        with console.status("building the tiny Qwen2-VL" if tiny else f"loading {args.model}"):
            loaded = load(args, build_tiny(Path(tmp)) if tiny else None)
        measures, how = run(args, loaded, states, offered, steps, console)
    name = "tiny random Qwen2-VL (tests/tiny_vlm.py)" if tiny else args.model.name
    device = str(loaded.device)

    table = Table(title=f"Selective vs full state representation: {task.id} "
                        f"({len(plan)}-step plan{f', {padded} padded' if padded else ''}), "
                        f"{name} in {loaded.dtype} on {device}, median of {args.repeats} cold "
                        "prior calls")
    for column in ("step", "representation", "prompt tokens", "images", "peak MB", "s / call"):
        table.add_column(column, justify="left" if column == "representation" else "right")
    by = {(m.step, m.representation): m for m in measures}
    for step in steps:
        sel, full = by[(step, "selective")], by[(step, "full")]
        for m in (sel, full):
            table.add_row(str(step), m.representation, str(m.prompt_tokens), str(m.images),
                          f"{m.peak_mb:.1f}", f"{m.seconds:.3f}")
        table.add_row(str(step), "full / selective", ratio(full.prompt_tokens, sel.prompt_tokens),
                      ratio(full.images, sel.images), ratio(full.peak_mb, sel.peak_mb),
                      ratio(full.seconds, sel.seconds), end_section=True)
    print_table(console, table, machine=True)
    console.print(f"peak MB: {how}; {torch.get_num_threads()} torch threads; "
                  f"{len(offered[steps[-1]])} candidates at step {steps[-1]}", highlight=False)
    generated = "; ".join(
        f"step {step}: " + ", ".join(f"{r} {by[(step, r)].work['tokens_generated']}"
                                     for r in REPRESENTATIONS) for step in steps)
    console.print(f"tokens describe generated per call (its note; at most {args.note_tokens}, "
                  f"a share of s / call): {generated}", highlight=False)
    if tiny:
        console.print("The tiny random model's memory and timings show the mechanism (what "
                      "grows with the frames kept), not a real VLM's costs: those need --model "
                      "on a GPU.", highlight=False)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({
            "machine": describe(), "device": device, "dtype": loaded.dtype,
            "torch_threads": torch.get_num_threads(), "model": name, "tiny": tiny,
            "task": task.id, "goal": task.goal, "plan_length": len(plan), "padded": padded,
            "actions": actions, "steps": steps, "repeats": args.repeats,
            "note_tokens_budget": args.note_tokens, "memory": how,
            "system_prompt": "babyai VISUAL_JSON_SYSTEM_PROMPT",
            "measures": [asdict(m) for m in measures],
        }, indent=1) + "\n")


if __name__ == "__main__":
    main()
