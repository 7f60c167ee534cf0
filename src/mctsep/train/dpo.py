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

Vision rows (``{"prompt", "chosen", "rejected", "images"}``) on a vision-language base model
train with its processor (TRL's vision preference collator: ``train.vision``); as in the
paper's multi-modal DPO only the language backbone learns (``train.vision_dpo`` false): a fresh
LoRA goes on the decoder only, and an incoming adapter's vision-tower LoRA is frozen after TRL
set the trainer up. TRL computes no reference log-probs up front for vision rows.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

from mctsep.config import TrainConfig
from mctsep.core.errors import TrainError
from mctsep.train import checkpoints, lora, output, trainer_setup, vision
from mctsep.train.output import TrainResult
from mctsep.train.rows import Message, chat_ids, check_messages, fit_prompt_rows, require_rows
from mctsep.train.shared_prompt import labels_only_lm_head, shared_prompt_forward


def clean_dpo_rows(rows: Sequence[Any]) -> list[dict[str, Any]]:
    """Rows with only prompt / chosen / rejected, checked; TrainError names the first bad row."""
    require_rows(rows, "DPO")
    clean = []
    for i, row in enumerate(rows):
        missing = [k for k in ("prompt", "chosen", "rejected") if k not in row]
        if missing:
            raise TrainError(
                f"DPO row {i} lacks {', '.join(missing)} (has {sorted(row)}): expected "
                f"{{'prompt': [...], 'chosen': [assistant], 'rejected': [assistant]}}"
            )
        item = {
            "prompt": check_messages(row["prompt"], f"DPO row {i} 'prompt'"),
            "chosen": check_messages(row["chosen"], f"DPO row {i} 'chosen'", assistant_only=True),
            "rejected": check_messages(
                row["rejected"], f"DPO row {i} 'rejected'", assistant_only=True
            ),
        }
        if item["chosen"] == item["rejected"]:
            raise TrainError(f"DPO row {i} has the same chosen and rejected reply")
        if vision.is_vision_row(row):
            item["images"] = vision.check_images(row, f"DPO row {i}")
        clean.append(item)
    if len({vision.is_vision_row(r) for r in clean}) > 1:
        raise TrainError("DPO rows mix vision rows (with 'images') and text rows: use one")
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
        lora.load_base(base, dtype), first, adapter_name="first", local_files_only=True
    )
    model.load_adapter(str(second), adapter_name="second", local_files_only=True)
    model.add_weighted_adapter(
        ["first", "second"], [1.0, 1.0], adapter_name="combined", combination_type="cat"
    )
    output.save_adapter(model, folder, "combined")


class Reference:
    """How DPO starts and what it compares against: the model handed to TRL, TRL's fix-ups, saving.

    The default is a fresh LoRA against the base model (DPO without an incoming adapter); each
    ``train.reference`` mode is one subclass below.
    """

    name = "base"

    def __init__(self, config: TrainConfig, base: Path, dtype: torch.dtype, adapter: Path | None,
                 language_only: bool = False):
        self.config, self.base, self.dtype, self.adapter = config, base, dtype, adapter
        # a vision-language model's DPO trains its language backbone only (train.vision_dpo)
        self.language_only = language_only

    def fresh_lora(self, model: Any) -> Any:
        """The LoRA config of an adapter trained from scratch on ``model``."""
        return lora.lora_config(self.config,
                                vision.language_only(model) if self.language_only else None)

    def start(self, model: Any) -> tuple[Any, Any]:
        """(the model DPOTrainer trains, the peft_config it adds, or None)."""
        return model, self.fresh_lora(model)

    def after_init(self, trainer: Any) -> None:
        """Adjust what DPOTrainer set up before training starts."""

    def freeze(self, trainer: Any) -> None:
        """Last before training: keep the vision tower's LoRA as it came, where asked."""
        if self.language_only:
            vision.freeze_vision(trainer.model)

    def save(self, trainer: Any, stage: Path) -> None:
        """Write the trained adapter, on the base model, into ``stage``."""
        output.save_adapter(trainer.model, stage)


class BaseReference(Reference):
    """``"base"``: train the incoming adapter; the reference is the adapter-disabled base model."""

    def start(self, model: Any) -> tuple[Any, Any]:
        from peft import PeftModel

        trainable = PeftModel.from_pretrained(
            model, self.adapter, is_trainable=True, local_files_only=True
        )
        return trainable, None

    def after_init(self, trainer: Any) -> None:
        if "ref" in trainer.model.peft_config:
            # TRL made a frozen copy of the incoming adapter to serve as reference; without it
            # TRL's reference is the adapter-disabled base model, which "base" asks for.
            trainer.model.delete_adapter("ref")
            trainer.model.set_adapter("default")


class StartCopyReference(BaseReference):
    """``"start_copy"``: train the incoming adapter against TRL's frozen copy of it."""

    name = "start_copy"

    def after_init(self, trainer: Any) -> None:
        pass


class MergedStartReference(Reference):
    """``"start"``: merge the incoming adapter, train a fresh LoRA on top, concatenate the two."""

    name = "start"

    def start(self, model: Any) -> tuple[Any, Any]:
        from peft import PeftModel

        merged = PeftModel.from_pretrained(model, self.adapter, local_files_only=True)
        merged = merged.merge_and_unload()
        return merged, self.fresh_lora(merged)

    def save(self, trainer: Any, stage: Path) -> None:
        assert self.adapter is not None
        delta = stage / ".delta"
        output.save_adapter(trainer.model, delta)
        # The training model is done with: free it before loading the base again.
        trainer.accelerator.free_memory()  # it holds the prepared model and optimizer
        trainer.model = trainer.model_wrapped = trainer.optimizer = None
        trainer_setup.release()
        concat_adapters(self.base, self.dtype, self.adapter, delta, stage)
        shutil.rmtree(delta, ignore_errors=True)


REFERENCES: dict[str, type[Reference]] = {
    "base": BaseReference,
    "start_copy": StartCopyReference,
    "start": MergedStartReference,
}


def check_reference(config: TrainConfig, adapter: Path | None, visual: bool = False) -> None:
    """Refuse, before any model loads, a reference mode TRL cannot build."""
    if visual and config.precompute_reference:
        raise TrainError("precompute_reference: true is not supported for vision rows (TRL "
                         "processes their images batch by batch): set "
                         "train.precompute_reference: false")
    if adapter is not None and config.precompute_reference and config.reference == "base":
        raise TrainError(
            "precompute_reference: true needs reference 'start' or 'start_copy' when DPO starts "
            "from an adapter (TRL computes the reference log-probs before 'base' mode's reference "
            "exists); set train.reference or train.precompute_reference: false"
        )


def reference_for(
    config: TrainConfig, base: Path, dtype: torch.dtype, adapter: Path | None,
    visual: bool = False,
) -> Reference:
    """The reference mode to train with; without an incoming adapter all modes are the same.
    ``visual``: vision rows on a vision-language model (its backbone only, unless
    ``train.vision_dpo``)."""
    check_reference(config, adapter, visual)
    language_only = visual and not config.vision_dpo
    if adapter is None:
        return Reference(config, base, dtype, None, language_only)
    return REFERENCES[config.reference](config, base, dtype, adapter, language_only)


@contextmanager
def _prompt_forward(model: Any, shared: bool) -> Iterator[None]:
    """Around the DPOTrainer's life, with ``train.dpo_shared_prompt``: each pair's prompt run
    once, on the backbone TRL's fused LM head calls (the causal LM's ``base_model``; TRL's LoRA
    goes into its layers in place, so it is the same module before and after the trainer wraps
    it), and the LM head run on the completion tokens only."""
    if not shared:
        yield
        return
    causal = model.get_base_model() if hasattr(model, "get_base_model") else model
    with shared_prompt_forward(causal.base_model), labels_only_lm_head():
        yield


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
    from trl import DPOConfig, DPOTrainer

    config = config or TrainConfig()
    clean = clean_dpo_rows(rows)
    visual = vision.is_vision_row(clean[0])
    check_reference(config, adapter, visual)
    base, device, dtype, tokenizer = lora.base_device_dtype_tokenizer(base_model, config)
    vision.check_base_fits("vision" if visual else "prompt_completion", tokenizer, base)

    if visual:
        clean, stats = vision.fit_vision_rows(clean, tokenizer, config, "DPO",
                                              ["chosen", "rejected"])
    else:

        def length(prompt: list[Message], row: dict[str, Any]) -> int:
            return max(len(chat_ids(tokenizer, prompt + row[key]))
                       for key in ("chosen", "rejected"))

        clean, stats = fit_prompt_rows(clean, length, config, "DPO")

    model = lora.load_base(base, dtype)
    if adapter is not None:
        adapter = Path(adapter)
        lora.check_adapter_dir(adapter, model, base)
    reference = reference_for(config, base, dtype, adapter, visual)
    model, peft_config = reference.start(model)
    dataset = vision.vision_dataset(clean) if visual else Dataset.from_list(clean)

    out = Path(out)
    saved = checkpoints.for_stage(out, rows, config, stage="dpo", base=base, adapter=adapter)
    with (saved.kept_until_done(), output.staged_dir(out) as stage,
          trainer_setup.quiet_threads(config.threads)):
        work = stage / ".work"
        args = DPOConfig(
            **trainer_setup.trainer_args(
                config,
                work,
                device,
                dtype,
                config.dpo_learning_rate or config.learning_rate,
                config.dpo_epochs,
            )
            | saved.trainer_args(),
            beta=config.beta,
            # RPO: TRL's "sft" loss is the chosen side's mean token NLL, weighted beside DPO's
            loss_type=[config.loss_type, "sft"] if config.rpo_alpha else [config.loss_type],
            loss_weights=[1.0, config.rpo_alpha] if config.rpo_alpha else None,
            precompute_ref_log_probs=config.precompute_reference,
        )
        # TRL computes the reference log-probs in its constructor, and trains in train()
        with _prompt_forward(model, config.dpo_shared_prompt and not visual):
            trainer = trainer_setup.quiet(
                DPOTrainer(
                    model=model,
                    ref_model=None,
                    args=args,
                    train_dataset=dataset,
                    processing_class=tokenizer,
                    peft_config=peft_config,
                    callbacks=saved.callbacks(callbacks),
                )
            )
            del model  # the trainer holds it; MergedStartReference.save frees it before reloading
            reference.after_init(trainer)
            reference.freeze(trainer)
            trainer.train(resume_from_checkpoint=saved.resume_from)
        shutil.rmtree(work, ignore_errors=True)
        info = {
            "base_model": str(base),
            "init_adapter": str(adapter) if adapter else None,
            "reference": reference.name,
            "config": config.model_dump(mode="json"),
        }
        reference.save(trainer, stage)
        result = output.finish(trainer, stage, out, "dpo", info, stats)
    return result
