"""Training a vision-language policy: its model and processor, image rows, and which LoRA learns.

The rows (``train.datasets``) are TRL's vision formats: conversational prompts whose user turns
hold ``{"type": "image"}`` placeholders, filled in order from the row's ``"images"`` (PNG paths).
TRL 1.16 trains them when the processing class is a processor (``ProcessorMixin``) and the
dataset has an ``images`` column: its vision collators (``DataCollatorForVisionLanguageModeling``
for SFT, ``DataCollatorForVisionPreference`` for DPO) render each row with the processor's chat
template and process its images on the fly, so the dataset holds images (``datasets.Image``,
read from the paths when a batch is drawn), not pixel tensors.

Fitting rows into ``train.max_length`` drops the oldest history turns (``rows.trim_history``);
under the ``full`` representation those turns hold frames, so while rows are fitted each image
sits in its placeholder (``attach_images``) and goes back to the ``images`` column after
(``detach_images``). Lengths are counted as the collators tokenise: TRL's ``apply_chat_template``
of the row, its prompt through the processor with the images, its reply through the tokenizer.

What learns (paper, appendix "Hyperparameters Details", multi-modal): SFT unfreezes the vision
tower (here: LoRA on its linear layers too, ``train.vision_sft``); DPO fine-tunes the language
backbone only (``train.vision_dpo`` false): a fresh LoRA is put on the decoder's linear layers
only, and an incoming adapter's vision-tower LoRA is kept, frozen (``freeze_vision``). The
decoder is what the model's ``get_decoder()`` returns; everything else with weights (the vision
tower, its merger or projector) counts as vision.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mctsep.config import TrainConfig
from mctsep.core.errors import TrainError
from mctsep.train.datasets import IMAGES
from mctsep.train.rows import RowStats, fit_prompt_rows

# -- models --------------------------------------------------------------------------------------


def is_vision_model(path: Path) -> bool:
    """Whether the folder holds an image-text-to-text model (Qwen2-VL, ...), by its config."""
    from transformers import AutoConfig
    from transformers.models.auto.modeling_auto import MODEL_FOR_IMAGE_TEXT_TO_TEXT_MAPPING_NAMES

    try:
        model_type = AutoConfig.from_pretrained(path, local_files_only=True).model_type
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return model_type in MODEL_FOR_IMAGE_TEXT_TO_TEXT_MAPPING_NAMES


def load_processor(path: Path) -> Any:
    """The folder's processor, as the vlm policy loads it, with a pad token for batches."""
    from mctsep.core.errors import PolicyError
    from mctsep.policy.backends.vlm.loading import load_processor as policy_processor

    try:
        processor = policy_processor(path)
    except PolicyError as exc:
        raise TrainError(str(exc)) from exc
    if not getattr(processor, "chat_template", None):
        raise TrainError(f"{path} has no chat template: train an instruct model that has one")
    tokenizer = processor.tokenizer
    if tokenizer.pad_token is None:
        tokenizer.pad_token = tokenizer.eos_token
    return processor


def decoder_prefix(model: Any) -> str:
    """The module name of the model's language backbone (``get_decoder()``), e.g.
    ``model.language_model`` in Qwen2-VL; under PEFT, with its wrapper's prefix."""
    decoder = model.get_decoder()
    for name, module in model.named_modules():
        if module is decoder:
            return name
    raise TrainError(f"cannot find the language backbone of {type(model).__name__}")


def language_only(model: Any) -> str:
    """PEFT's ``exclude_modules`` regex for a LoRA on the language backbone only: every module
    outside the decoder (``target_modules="all-linear"`` already leaves out the output head)."""
    return rf"^(?!{re.escape(decoder_prefix(model))}\.).*"


def freeze_vision(model: Any) -> int:
    """Stop training every parameter outside the language backbone (an incoming adapter's
    vision-tower LoRA); returns how many tensors were frozen."""
    prefix = decoder_prefix(model) + "."
    frozen = 0
    for name, param in model.named_parameters():
        if param.requires_grad and not name.startswith(prefix):
            param.requires_grad_(False)
            frozen += 1
    return frozen


# -- rows ----------------------------------------------------------------------------------------


def is_vision_row(row: dict[str, Any]) -> bool:
    return IMAGES in row


def _placeholders(messages: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [part for m in messages if isinstance(m.get("content"), list)
            for part in m["content"] if isinstance(part, dict) and part.get("type") == "image"]


def check_images(row: dict[str, Any], where: str) -> list[str]:
    """The row's image paths, each an existing file, one per placeholder (else TrainError)."""
    images = row.get(IMAGES)
    if not isinstance(images, list) or not all(isinstance(p, str) for p in images):
        raise TrainError(f"{where} 'images' must be a list of image file paths")
    count = len(_placeholders(row["prompt"]))
    if count != len(images):
        raise TrainError(f"{where} has {count} image placeholders but {len(images)} images")
    missing = [p for p in images if not Path(p).is_file()]
    if missing:
        raise TrainError(f"{where}: image file not found: {missing[0]} (rows name frames "
                         "relative to their JSONL file: read them with train.datasets."
                         "read_jsonl)")
    return images


def attach_images(row: dict[str, Any]) -> dict[str, Any]:
    """The row with each image path in its placeholder (``{"type": "image", "image": path}``)
    and no ``images`` column: trimming turns then drops their images with them."""
    paths = iter(row[IMAGES])
    prompt = [{**m, "content": [{**p, "image": next(paths)} if p.get("type") == "image" else p
                                for p in m["content"]]} if isinstance(m["content"], list) else m
              for m in row["prompt"]]
    return {k: v for k, v in {**row, "prompt": prompt}.items() if k != IMAGES}


def detach_images(row: dict[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`attach_images`: placeholders, and the paths in ``images``."""
    images = [p["image"] for p in _placeholders(row["prompt"])]
    prompt = [{**m, "content": [{"type": "image"} if p.get("type") == "image" else p
                                for p in m["content"]]} if isinstance(m["content"], list) else m
              for m in row["prompt"]]
    return {**row, "prompt": prompt, IMAGES: images}


class VisionLength:
    """Tokens of a vision row as TRL's collator makes them: prompt (with its images expanded
    by the processor) + the longest of ``replies`` (``["completion"]``; DPO: chosen and
    rejected). Rows must have their images attached (:func:`attach_images`)."""

    def __init__(self, processor: Any, replies: Sequence[str]) -> None:
        self.processor = processor
        self.replies = tuple(replies)
        self._images: dict[str, Any] = {}

    def _image(self, path: str) -> Any:
        if path not in self._images:
            from PIL import Image

            with Image.open(path) as image:
                self._images[path] = image.convert("RGB")
        return self._images[path]

    def __call__(self, prompt: list[dict[str, Any]], row: dict[str, Any]) -> int:
        from trl.data_utils import apply_chat_template

        detached = detach_images({"prompt": prompt})
        images = [self._image(p) for p in detached[IMAGES]]
        longest = 0
        for key in self.replies:
            text = apply_chat_template({"prompt": detached["prompt"], "completion": row[key]},
                                       self.processor)
            ids = self.processor(text=[text["prompt"]], images=images or None,
                                 add_special_tokens=False)["input_ids"][0]
            reply = self.processor.tokenizer(text["completion"], add_special_tokens=False)
            longest = max(longest, len(ids) + len(reply["input_ids"]))
        return longest


def check_base_fits(kind: str, processing: Any, base: Path) -> None:
    """Vision rows need a vision-language base model and text rows a text one (one line)."""
    visual = hasattr(processing, "image_processor")  # a processor, not a tokenizer
    if kind == "vision" and not visual:
        raise TrainError(f"vision rows (with 'images') need a vision-language base model; "
                         f"{base} is a text model")
    if kind != "vision" and visual:
        raise TrainError(f"{base} is a vision-language model: it trains on vision rows (the "
                         "rows policy.backend=vlm writes)")


def fit_vision_rows(
    rows: list[dict[str, Any]], processor: Any, config: TrainConfig, kind: str,
    replies: Sequence[str],
) -> tuple[list[dict[str, Any]], RowStats]:
    """Vision rows that fit ``max_length`` (``fit_prompt_rows``; trimmed turns drop their
    images with them), counted as TRL's vision collator tokenises them."""
    length = VisionLength(processor, replies)
    fitted, stats = fit_prompt_rows([attach_images(r) for r in rows], length, config, kind)
    return [detach_images(r) for r in fitted], stats


def vision_dataset(rows: list[dict[str, Any]]) -> Any:
    """A ``datasets.Dataset`` of the rows whose ``images`` column is read as PIL images."""
    from datasets import Dataset, Image, List

    return Dataset.from_list(rows).cast_column(IMAGES, List(Image()))
