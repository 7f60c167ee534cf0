"""Loading a vision-language model and its processor from a local folder, offline.

The model, its dtype, device and LoRA adapter load as the text backend's do
(``backends.hf.loading.load_pretrained``); only the classes differ: AutoModelForImageTextToText
and AutoProcessor. One difference in the processor: Qwen2-VL's processor also holds a video
processor, which needs torchvision, which mctsep does not install (its CPU wheel is not the one
on PyPI, and frames are images). Where a sub-processor cannot load for want of such a library,
the processor is built without it from the folder's tokenizer, image processor and chat template
(``image_only_processor``); everything mctsep sends through it is text and images.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import mctsep.core.offline  # noqa: F401  (before transformers: no network)

# isort: split

from mctsep.policy.backends.hf.loading import (
    MODEL_FOLDER_ERRORS,
    LoadedModel,
    load_pretrained,
    resolve_model_path,
)
from mctsep.policy.base import PolicyError

_KEPT = ("image_processor", "tokenizer")


def model_folder(model: str | Path | None) -> Path:
    """The local folder of ``policy.model``; the vlm backend has no built-in default."""
    if model is None:
        raise PolicyError("policy.backend=vlm needs policy.model: the folder of a local "
                          "vision-language model (e.g. Qwen2-VL-2B-Instruct), nothing is "
                          "downloaded")
    return resolve_model_path(model)


def load_vlm(
    model: str | Path | None, adapter: str | Path | None = None, device: str = "auto",
    dtype: str = "auto",
) -> LoadedModel:
    """Model + processor (``LoadedModel.tokenizer`` holds the processor), ready for inference."""
    from transformers import AutoModelForImageTextToText

    return load_pretrained(model_folder(model), adapter, device, dtype,
                           network_class=AutoModelForImageTextToText, preprocessor=load_processor,
                           what="a vision-language (image-text-to-text) model")


def load_processor(path: Path) -> Any:
    """The folder's processor (AutoProcessor), or without the sub-processors that need a
    library not installed (module docstring)."""
    from transformers import AutoProcessor

    try:
        return AutoProcessor.from_pretrained(path, local_files_only=True)
    except ImportError as exc:
        return image_only_processor(path, exc)


def image_only_processor(path: Path, why: ImportError | None = None) -> Any:
    """The folder's processor class, made of its tokenizer and image processor only."""
    from transformers import AutoImageProcessor, AutoTokenizer
    from transformers.models.auto.processing_auto import processor_class_from_name

    name = _processor_class_name(path)
    base = processor_class_from_name(name) if name else None
    if base is None or not set(_KEPT) <= set(base.get_attributes()):
        raise PolicyError(f"cannot load the processor of {path}: {why or 'no processor class'}")
    kept = [a for a in base.get_attributes() if a in _KEPT]
    image_only = type(f"ImageOnly{base.__name__}", (base,), {
        "__doc__": f"{base.__name__} without its other sub-processors (images and text only).",
        "get_attributes": classmethod(lambda cls: list(kept)),
    })
    try:
        tokenizer = AutoTokenizer.from_pretrained(path, local_files_only=True)
        return image_only(
            image_processor=AutoImageProcessor.from_pretrained(path, local_files_only=True),
            tokenizer=tokenizer,
            chat_template=_chat_template(path) or getattr(tokenizer, "chat_template", None),
        )
    except (*MODEL_FOLDER_ERRORS, ImportError) as exc:
        raise PolicyError(f"cannot load the processor of {path}: {exc}") from exc


def _read(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _processor_class_name(path: Path) -> str | None:
    for name in ("processor_config.json", "preprocessor_config.json", "tokenizer_config.json"):
        found = _read(path / name).get("processor_class")
        if isinstance(found, str):
            return found.removeprefix("ImageOnly")
    from transformers.models.auto.processing_auto import PROCESSOR_MAPPING_NAMES

    model_type = _read(path / "config.json").get("model_type")
    found = PROCESSOR_MAPPING_NAMES.get(model_type) if isinstance(model_type, str) else None
    return found if isinstance(found, str) else None


def _chat_template(path: Path) -> str | None:
    """The processor's chat template as save_pretrained writes it (a .jinja file, or JSON)."""
    jinja = path / "chat_template.jinja"
    if jinja.is_file():
        return jinja.read_text(encoding="utf-8")
    for name in ("chat_template.json", "processor_config.json"):
        found = _read(path / name).get("chat_template")
        if isinstance(found, str):
            return found
    return None
