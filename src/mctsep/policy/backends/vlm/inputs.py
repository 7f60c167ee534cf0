"""What a multimodal prompt feeds the model: the images' tensors and every token's position.

Positions. A text model's token i sits at position i, so extending a cached prefix by k tokens
feeds positions len..len+k-1 and nobody passes them. Qwen2-VL's multimodal rotary embedding
(M-RoPE) gives every token three positions (temporal, height, width): an image's N tokens get a
grid of positions starting where the text stopped, and the text after it resumes at the grid's
largest position + 1, not at the image's end in the sequence. Left to itself, the model works
these out from the whole prompt on a fresh forward only, and afterwards from a "rope delta" it
keeps from the LAST prompt it saw (``Qwen2VLModel.rope_deltas``): wrong for a cached prefix of
another prompt. So the policy computes the whole prompt's positions itself (the model's own
``get_rope_index``, pure index arithmetic) and feeds each forward its slice: a prefill from a
cached prefix, the candidates' trie (text: all three rows equal, from :func:`next_position`)
and every generated token. tests/policy/backends/vlm check the cached paths against one full
forward per prompt, where the model computes positions itself.

A model without ``get_rope_index`` has plain 1-D positions, 0..n-1.
"""

from __future__ import annotations

from typing import Any

import torch
from transformers import PreTrainedModel

from mctsep.policy.multimodal import EncodedImage, MultimodalPrompt


def image_inputs(images: list[EncodedImage], device: torch.device) -> dict[str, Any]:
    """The processor tensors of ``images`` concatenated along dimension 0 (Qwen2-VL's
    ``pixel_values`` rows are patches, ``image_grid_thw`` one row per image)."""
    if not images:
        return {}
    keys = images[0].inputs.keys()
    return {k: torch.cat([im.inputs[k] for im in images], dim=0).to(device) for k in keys}


def _rope_index(model: PreTrainedModel) -> Any:
    return getattr(getattr(model, "model", None), "get_rope_index", None)


def positions(
    model: PreTrainedModel, prompt: MultimodalPrompt, device: torch.device
) -> torch.Tensor:
    """Every token's position: [3, 1, n] for M-RoPE models with images in the prompt,
    [1, n] (0..n-1) otherwise (a prompt without images has Qwen2-VL's text positions too)."""
    n = len(prompt)
    rope_index = _rope_index(model)
    if rope_index is None or not prompt.images:
        return torch.arange(n, device=device).unsqueeze(0)
    grids = image_inputs([span.image for span in prompt.images], device).get("image_grid_thw")
    found, _ = rope_index(
        input_ids=torch.tensor([prompt.ids], device=device),
        mm_token_type_ids=torch.tensor([prompt.token_types()], device=device),
        image_grid_thw=grids,
    )
    return found


def next_position(model: PreTrainedModel, prompt: MultimodalPrompt, device: torch.device) -> int:
    """The position of a text token right after ``prompt`` (its last token is text)."""
    return int(positions(model, prompt, device)[..., -1].max()) + 1
