"""SFT stage: TRL's SFTTrainer with a PEFT LoRA adapter, loss on the action tokens only.

Paper, "Imitation Learning with Expert Trajectory" and "Fine-Tuning with Success Trajectory
Data": minimise -sum_t log pi(a_t | s_{t-1}). Two row formats (``train/datasets.py``):

- ``{"prompt": messages(s_{t-1}), "completion": [assistant a_t]}`` (the default): handed to TRL
  as conversational prompt-completion rows; TRL's completion-only loss trains a_t (and the
  end-of-turn token after it, so the model learns to stop).
- ``{"messages": [...]}``, one row per trajectory: every assistant turn is a target. TRL's
  ``assistant_only_loss`` needs ``{% generation %}`` markers in the chat template, which
  SmolLM2's ChatML template lacks (and TRL ships no training template for it), so these rows are
  tokenised here into ``input_ids`` + ``labels`` (-100 outside assistant turns), a format TRL
  takes as is.

- vision rows (``{"prompt", "completion", "images"}``, a vision-language policy's:
  ``train.datasets``) on a vision-language base model: TRL's vision collator with the model's
  processor, loss on the reply ``{"what_you_see": ..., "action": ...}`` (``train.vision``;
  ``train.vision_sft`` puts LoRA on the vision tower too, as the paper trains it).

Extra row keys (task, actions, step, source, ...) are dropped before TRL sees the rows.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mctsep.config import TrainConfig
from mctsep.core.errors import TrainError
from mctsep.train import checkpoints, lora, output, trainer_setup, vision
from mctsep.train.output import TrainResult
from mctsep.train.rows import (
    Message,
    RowStats,
    chat_ids,
    check_messages,
    common_prefix,
    fit_prompt_rows,
    report_fit,
    require_rows,
)


def _clean_rows(rows: Sequence[Any]) -> tuple[str, list[dict[str, Any]]]:
    """("prompt_completion" | "messages" | "vision", rows with only the keys TRL needs), or
    TrainError."""
    require_rows(rows, "SFT")
    kinds = set()
    clean = []
    for i, row in enumerate(rows):
        if "prompt" in row and "completion" in row:
            item = {
                "prompt": check_messages(row["prompt"], f"SFT row {i} 'prompt'"),
                "completion": check_messages(
                    row["completion"], f"SFT row {i} 'completion'", assistant_only=True
                ),
            }
            if vision.is_vision_row(row):
                kinds.add("vision")
                item["images"] = vision.check_images(row, f"SFT row {i}")
            else:
                kinds.add("prompt_completion")
            clean.append(item)
        elif "messages" in row:
            kinds.add("messages")
            messages = check_messages(row["messages"], f"SFT row {i} 'messages'")
            if not any(m["role"] == "assistant" for m in messages[1:]):
                raise TrainError(f"SFT row {i} 'messages' has no assistant turn to train on")
            clean.append({"messages": messages})
        else:
            raise TrainError(
                f"SFT row {i} has keys {sorted(row)}: expected 'prompt' + 'completion' or "
                f"'messages' (train/datasets.py writes both)"
            )
    if len(kinds) > 1:
        raise TrainError(f"SFT rows mix the {' and '.join(sorted(kinds))} formats: use one")
    return kinds.pop(), clean


def tokenize_conversation(tokenizer: Any, messages: list[Message]) -> dict[str, list[int]]:
    """input_ids of the conversation, labels = the ids on assistant turns and -100 elsewhere.

    Each assistant turn spans from the end of the rendered conversation before it (with the
    generation prompt) to the end of the conversation through it, the same boundaries TRL draws
    for a prompt-completion row; so both formats train the same tokens.
    """
    ids = chat_ids(tokenizer, messages)
    labels = [-100] * len(ids)
    for i, msg in enumerate(messages):
        if msg["role"] != "assistant" or i == 0:
            continue
        before = chat_ids(tokenizer, messages[:i], generation_prompt=True)
        through = chat_ids(tokenizer, messages[: i + 1])
        if ids[: len(through)] != through:
            raise TrainError(
                "the chat template renders a conversation's start differently once more turns "
                "follow, so assistant turns cannot be located: use prompt/completion SFT rows"
            )
        start = common_prefix(before, through)
        labels[start : len(through)] = ids[start : len(through)]
    return {"input_ids": ids, "labels": labels}


def _fit_conversations(
    rows: list[dict[str, Any]], tokenizer: Any, config: TrainConfig
) -> tuple[list[dict[str, Any]], RowStats]:
    """Tokenised {"messages"} rows; a trajectory longer than max_length is dropped (or error).

    Trimming a whole trajectory's history would change the context of its later actions only
    partly, so it is not attempted; prompt/completion rows trim per step instead.
    """
    stats = RowStats(total=len(rows))
    kept = []
    for i, row in enumerate(rows):
        encoded = tokenize_conversation(tokenizer, row["messages"])
        n = len(encoded["input_ids"])
        if n > config.max_length:
            if config.long_rows == "error":
                raise TrainError(
                    f"SFT row {i} has {n} tokens, more than train.max_length={config.max_length}"
                )
            stats.dropped += 1
            stats.count(row, "dropped")
            continue
        stats.count(row, "kept")
        stats.longest = max(stats.longest, n)
        kept.append(encoded)
    report_fit(stats, config, "SFT")
    return kept, stats


def train_sft(
    base_model: str | Path | None,
    rows: Sequence[dict[str, Any]],
    out: Path,
    config: TrainConfig | None = None,
    adapter: Path | None = None,
    callbacks: Sequence[Any] | None = None,
) -> TrainResult:
    """Fine-tune a LoRA adapter on SFT rows; write it (and training_log.json) to ``out``.

    ``base_model``: a local HF folder (None: the default SmolLM2-135M-Instruct). ``adapter``:
    an adapter to keep training (the previous iteration's), else a fresh rank-r LoRA on every
    linear layer. ``out`` appears complete or not at all (an existing one is replaced).
    """
    from datasets import Dataset
    from peft import PeftModel
    from trl import SFTConfig, SFTTrainer

    config = config or TrainConfig()
    kind, clean = _clean_rows(rows)
    base, device, dtype, tokenizer = lora.base_device_dtype_tokenizer(base_model, config)
    vision.check_base_fits(kind, tokenizer, base)
    if kind == "vision":
        clean, stats = vision.fit_vision_rows(clean, tokenizer, config, "SFT", ["completion"])
    elif kind == "prompt_completion":

        def length(prompt: list[Message], row: dict[str, Any]) -> int:
            return len(chat_ids(tokenizer, prompt + row["completion"]))

        clean, stats = fit_prompt_rows(clean, length, config, "SFT")
    else:
        clean, stats = _fit_conversations(clean, tokenizer, config)

    model = lora.load_base(base, dtype)
    peft_config = None
    if adapter is not None:
        adapter = Path(adapter)
        lora.check_adapter_dir(adapter, model, base)
        model = PeftModel.from_pretrained(model, adapter, is_trainable=True, local_files_only=True)
        if kind == "vision" and not config.vision_sft:
            vision.freeze_vision(model)
    else:
        train_tower = kind != "vision" or config.vision_sft
        peft_config = lora.lora_config(config, None if train_tower else vision.language_only(model))
    dataset = vision.vision_dataset(clean) if kind == "vision" else Dataset.from_list(clean)

    out = Path(out)
    saved = checkpoints.for_stage(out, rows, config, stage="sft", base=base, adapter=adapter)
    with (saved.kept_until_done(), output.staged_dir(out) as stage,
          trainer_setup.quiet_threads(config.threads)):
        work = stage / ".work"
        args = SFTConfig(
            **trainer_setup.trainer_args(config, work, device, dtype, config.learning_rate)
            | saved.trainer_args(),
            # prompt-completion: TRL masks the prompt; messages: our labels are used as they are
            completion_only_loss=True if kind != "messages" else None,
            packing=False,
        )
        trainer = trainer_setup.quiet(
            SFTTrainer(
                model=model,
                args=args,
                train_dataset=dataset,
                processing_class=tokenizer,
                peft_config=peft_config,
                callbacks=saved.callbacks(callbacks),
            )
        )
        trainer.train(resume_from_checkpoint=saved.resume_from)
        shutil.rmtree(work, ignore_errors=True)
        output.save_adapter(trainer.model, stage)
        info = {
            "base_model": str(base),
            "init_adapter": str(adapter) if adapter else None,
            "row_format": kind,
            "config": config.model_dump(mode="json"),
        }
        result = output.finish(trainer, stage, out, "sft", info, stats)
    return result
