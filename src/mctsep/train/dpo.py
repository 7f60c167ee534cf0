"""DPO stage: TRL's DPOTrainer (sigmoid loss, beta 0.5) on a PEFT LoRA adapter.

Paper, "Preference Optimization with Preference Data": for each (s_{t-1}, a_w, a_l) in P,
minimise -log sigmoid(beta * (log pi/pi_ref (a_w|s) - log pi/pi_ref (a_l|s))). Rows are
``{"prompt": messages(s_{t-1}), "chosen": [assistant a_w], "rejected": [assistant a_l]}``.

How each ``TrainConfig.reference`` mode is built with TRL 1.16 (read its dpo_trainer.py):

- TRL, given a PEFT model and no ``ref_model``, computes the reference with the adapter
  disabled; and if the model already carries a trained adapter it first copies it to a frozen
  adapter named "ref" and uses that instead.
- ``"base"``: the incoming adapter is loaded trainable; after TRL made its "ref" copy, the copy
  is deleted again, so the reference falls back to the adapter-disabled base model.
- ``"start_copy"``: the same, keeping TRL's "ref" copy (reference = the policy at the start).
- ``"start"``: the incoming adapter is merged into the base; TRL adds a fresh LoRA via
  ``peft_config``, the reference is the merged model with that adapter disabled. The trained
  delta lives on the merged weights, so it is concatenated with the incoming adapter
  (PEFT ``add_weighted_adapter(..., combination_type="cat")``, exact) into one adapter on the
  base model, which is what every loader in mctsep expects.

Without an incoming adapter all three are the same: a fresh adapter against the base model.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from mctsep.config import TrainConfig
from mctsep.train import common
from mctsep.train.common import TrainError, TrainResult


def clean_dpo_rows(rows: Sequence[Any]) -> list[dict[str, Any]]:
    """Rows with only prompt / chosen / rejected, checked; TrainError names the first bad row."""
    common.require_rows(rows, "DPO")
    clean = []
    for i, row in enumerate(rows):
        missing = [k for k in ("prompt", "chosen", "rejected") if k not in row]
        if missing:
            raise TrainError(
                f"DPO row {i} lacks {', '.join(missing)} (has {sorted(row)}): expected "
                f"{{'prompt': [...], 'chosen': [assistant], 'rejected': [assistant]}}"
            )
        item = {
            "prompt": common.check_messages(row["prompt"], f"DPO row {i} 'prompt'"),
            "chosen": common.check_messages(
                row["chosen"], f"DPO row {i} 'chosen'", assistant_only=True
            ),
            "rejected": common.check_messages(
                row["rejected"], f"DPO row {i} 'rejected'", assistant_only=True
            ),
        }
        if item["chosen"] == item["rejected"]:
            raise TrainError(f"DPO row {i} has the same chosen and rejected reply")
        clean.append(item)
    return clean


def concat_adapters(
    base: Path, dtype: torch.dtype, first: Path, second: Path, folder: Path
) -> None:
    """Write to ``folder`` one adapter on ``base`` equal to applying ``first`` then ``second``.

    ``second`` was trained on base + first merged; LoRA deltas add, so stacking the two
    (B = [s1 B1, s2 B2], A = [A1; A2]) reproduces merged + second exactly, at rank r1 + r2.
    """
    from peft import PeftModel

    model = PeftModel.from_pretrained(
        common.load_base(base, dtype), first, adapter_name="first", local_files_only=True
    )
    model.load_adapter(str(second), adapter_name="second", local_files_only=True)
    model.add_weighted_adapter(
        ["first", "second"], [1.0, 1.0], adapter_name="combined", combination_type="cat"
    )
    common.save_adapter(model, folder, "combined")


def train_dpo(
    base_model: str | Path | None,
    rows: Sequence[dict[str, Any]],
    out: Path,
    config: TrainConfig | None = None,
    adapter: Path | None = None,
    callbacks: Sequence[Any] | None = None,
) -> TrainResult:
    """Preference-optimise on DPO rows from ``adapter`` (the SFT adapter; None: the base).

    Writes one LoRA adapter on ``base_model`` plus training_log.json (loss, rewards/margins,
    rewards/accuracies, ... per logging step) to ``out``, atomically.
    """
    from datasets import Dataset
    from peft import PeftModel
    from trl import DPOConfig, DPOTrainer

    config = config or TrainConfig()
    if adapter is not None and config.precompute_reference and config.reference == "base":
        raise TrainError(
            "precompute_reference: true needs reference 'start' or 'start_copy' when DPO starts "
            "from an adapter (TRL computes the reference log-probs before 'base' mode's reference "
            "exists); set train.reference or train.precompute_reference: false"
        )
    clean = clean_dpo_rows(rows)
    base = common.resolve_base(base_model)
    device, dtype = common.device_and_dtype(config)
    tokenizer = common.load_tokenizer(base)

    def length(prompt: list[common.Message], row: dict[str, Any]) -> int:
        return max(
            len(common.chat_ids(tokenizer, prompt + row[key])) for key in ("chosen", "rejected")
        )

    clean, stats = common.fit_prompt_rows(clean, length, config, "DPO")

    model = common.load_base(base, dtype)
    peft_config = None
    if adapter is not None:
        adapter = Path(adapter)
        common.check_adapter_dir(adapter, model, base)
    if adapter is None:
        peft_config = common.lora_config(config)
    elif config.reference == "start":
        merged = PeftModel.from_pretrained(model, adapter, local_files_only=True)
        model = merged.merge_and_unload()
        peft_config = common.lora_config(config)
    else:
        model = PeftModel.from_pretrained(model, adapter, is_trainable=True, local_files_only=True)

    out = Path(out)
    with common.staged_dir(out) as stage, common.quiet_threads(config.threads):
        work = stage / ".work"
        args = DPOConfig(
            **common.trainer_args(
                config, work, device, dtype, config.dpo_learning_rate or config.learning_rate,
                config.dpo_epochs,
            ),
            beta=config.beta,
            loss_type=[config.loss_type],
            precompute_ref_log_probs=config.precompute_reference,
        )
        trainer = common.quiet(DPOTrainer(
            model=model,
            ref_model=None,
            args=args,
            train_dataset=Dataset.from_list(clean),
            processing_class=tokenizer,
            peft_config=peft_config,
            callbacks=common.callbacks_list(callbacks),
        ))
        if adapter is not None and config.reference == "base" and "ref" in model.peft_config:
            # TRL made a frozen copy of the incoming adapter to serve as reference; without it
            # TRL's reference is the adapter-disabled base model, which "base" asks for.
            trainer.model.delete_adapter("ref")
            trainer.model.set_adapter("default")
        trainer.train()
        shutil.rmtree(work, ignore_errors=True)
        info = {
            "base_model": str(base),
            "init_adapter": str(adapter) if adapter else None,
            "reference": config.reference if adapter else "base",
            "config": config.model_dump(mode="json"),
        }
        if adapter is not None and config.reference == "start":
            delta = stage / ".delta"
            common.save_adapter(trainer.model, delta)
            # The training model is done with: free it before loading the base again.
            trainer.accelerator.free_memory()  # it holds the prepared model and optimizer
            trainer.model = trainer.model_wrapped = trainer.optimizer = None
            model = None
            common.release()
            concat_adapters(base, dtype, adapter, delta, stage)
            shutil.rmtree(delta, ignore_errors=True)
        else:
            common.save_adapter(trainer.model, stage)
        result = common.finish(trainer, stage, out, "dpo", info, stats)
    return result
