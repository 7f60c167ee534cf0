"""mctsep.stacked_adapters, and the archive storing a DPO adapter as the rank it adds."""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from mctsep.archive import MANIFEST, TAIL_FILE, pack, unpack, usable_adapter
from mctsep.stacked_adapters import join, scale_of, split


def lora(rank: int, seed: int, dtype: torch.dtype = torch.float16) -> dict[str, torch.Tensor]:
    torch.manual_seed(seed)
    # big enough that the weights, not the safetensors header, make the file's size
    return {"m.q_proj.lora_A.weight": torch.randn(rank, 64).to(dtype),
            "m.q_proj.lora_B.weight": torch.randn(48, rank).to(dtype),
            "m.embed.lora_embedding_A": torch.randn(rank, 80).to(dtype),
            "m.embed.lora_embedding_B": torch.randn(64, rank).to(dtype)}


def test_a_joined_adapter_splits_back_into_its_tail() -> None:
    first, tail = lora(4, 0), lora(3, 1)
    whole = join(first, tail, 2.0)
    assert whole["m.q_proj.lora_A.weight"].shape == (7, 64)
    assert whole["m.q_proj.lora_B.weight"].shape == (48, 7)
    assert torch.equal(whole["m.q_proj.lora_A.weight"][:4], first["m.q_proj.lora_A.weight"] * 2)
    assert torch.equal(whole["m.q_proj.lora_B.weight"][:, :4], first["m.q_proj.lora_B.weight"])
    back = split(whole, first, 2.0)
    assert back is not None and all(torch.equal(back[k], tail[k]) for k in tail)


def test_split_refuses_what_is_not_an_exact_prefix() -> None:
    first, tail = lora(4, 0), lora(3, 1)
    whole = join(first, tail, 2.0)
    assert split(whole, first, 1.0) is None  # another scaling: not this adapter's rows
    assert split(whole, lora(4, 5), 2.0) is None  # another adapter of the same rank
    assert split(whole, whole, 2.0) is None  # not a smaller rank
    assert split(first, whole, 2.0) is None
    assert split(whole, {k: v for k, v in first.items() if "embed" not in k}, 2.0) is None
    extra = {**whole, "steps": torch.arange(3)}
    assert split(extra, {**first, "steps": torch.arange(3)}, 2.0) is None  # not all LoRA
    nudged = dict(whole)
    nudged["m.q_proj.lora_B.weight"] = whole["m.q_proj.lora_B.weight"].clone()
    nudged["m.q_proj.lora_B.weight"][0, 0] += 1
    assert split(nudged, first, 2.0) is None


def test_scale_is_alpha_over_rank_and_unknown_under_patterns() -> None:
    assert scale_of({"r": 16, "lora_alpha": 32}) == 2.0
    assert scale_of({"r": 16, "lora_alpha": 32, "use_rslora": True}) == 8.0
    assert scale_of({"r": 16, "lora_alpha": 32, "rank_pattern": {"q_proj": 8}}) is None
    assert scale_of({"r": 0, "lora_alpha": 32}) is None
    assert scale_of({"lora_alpha": 32}) is None


def write_adapter(folder: Path, tensors: dict[str, torch.Tensor], rank: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "adapter_model.safetensors"
    save_file(tensors, str(path), metadata={"format": "pt"})
    (folder / "adapter_config.json").write_text(json.dumps({"r": rank, "lora_alpha": 2 * rank}))
    return path


def stacked_run(root: Path) -> tuple[Path, Path]:
    """A run folder with iteration 1's SFT-on-B adapter and a DPO adapter stacking it."""
    (root / "config.yaml").parent.mkdir(parents=True, exist_ok=True)
    (root / "config.yaml").write_text("env: {name: generated}\n")
    sft = write_adapter(root / "iter_1" / "adapter_sft", lora(4, 0), 4)
    # rank 4 scaled by its alpha / r = 8 / 4 = 2, as PEFT's cat concatenates it
    dpo = write_adapter(root / "iter_1" / "adapter", join(lora(4, 0), lora(4, 1), 2.0), 8)
    return sft, dpo


def packed_run(tmp_path: Path) -> tuple[Path, Path, Path, Path]:
    """(run folder, its archive, SFT adapter file, DPO adapter file), packed once."""
    run, dest = tmp_path / "run", tmp_path / "archive"
    sft, dpo = stacked_run(run)
    pack(run, dest)
    return run, dest, sft, dpo


def restored(dest: Path, into: Path) -> bytes:
    """The DPO adapter file unpacked from archive ``dest`` into ``into``."""
    unpack(dest, into)
    return (into / "iter_1" / "adapter" / "adapter_model.safetensors").read_bytes()


def dpo_entry(dest: Path) -> dict[str, object]:
    """The archive's manifest entry for iteration 1's DPO adapter."""
    return json.loads((dest / MANIFEST).read_text())["files"][
        "iter_1/adapter/adapter_model.safetensors"]


def test_the_archive_stores_a_stacked_adapter_as_its_tail_and_restores_it_bit_for_bit(
    tmp_path: Path
) -> None:
    run, dest, sft, dpo = packed_run(tmp_path)
    entry = dpo_entry(dest)
    assert entry["stacked_on"] == "iter_1/adapter_sft/adapter_model.safetensors"
    assert entry["scale"] == 2.0 and entry["stored"] == f"iter_1/adapter/{TAIL_FILE}"
    assert not (dest / "iter_1" / "adapter" / "adapter_model.safetensors").exists()
    tail = dest / "iter_1" / "adapter" / TAIL_FILE
    assert tail.stat().st_size < 0.6 * dpo.stat().st_size
    fresh = tmp_path / "fresh"
    assert restored(dest, fresh) == dpo.read_bytes()
    assert (fresh / "iter_1/adapter_sft/adapter_model.safetensors").read_bytes() == sft.read_bytes()
    # the demo's pick of one adapter and `mctsep eval --adapter` take it whole too
    picked = tmp_path / "picked"
    unpack(dest, picked, only="iter_1/adapter")
    assert (picked / "iter_1/adapter/adapter_model.safetensors").read_bytes() == dpo.read_bytes()
    usable = usable_adapter(dest / "iter_1" / "adapter", tmp_path / "cache")
    assert (usable / "adapter_model.safetensors").read_bytes() == dpo.read_bytes()
    again = pack(run, dest)  # nothing changed: nothing written, the tail kept
    assert (again.written, again.removed) == (0, 0) and tail.is_file()
    # a pack of the unpacked folder to a new archive gives the same stored bytes
    copy = tmp_path / "copy"
    pack(fresh, copy)
    assert (copy / "iter_1" / "adapter" / TAIL_FILE).read_bytes() == tail.read_bytes()


def test_a_stacked_adapter_whose_first_half_was_retrained_is_stored_whole_again(
    tmp_path: Path
) -> None:
    run, dest, _, dpo = packed_run(tmp_path)
    write_adapter(run / "iter_1" / "adapter_sft", lora(4, 7), 4)  # SFT on B redone, DPO kept
    pack(run, dest)
    assert "stacked_on" not in dpo_entry(dest)
    assert not (dest / "iter_1" / "adapter" / TAIL_FILE).exists()
    assert restored(dest, tmp_path / "fresh") == dpo.read_bytes()


def test_a_branch_shares_a_stacked_adapter_with_its_source(tmp_path: Path) -> None:
    _, source, _, dpo = packed_run(tmp_path)
    branch = tmp_path / "branch"
    unpack(source, branch, link=False)
    (branch / "config.yaml").write_text("env: {name: generated}\nloop: {iterations: 2}\n")
    dest = tmp_path / "results" / "branch"
    result = pack(branch, dest, base=source)
    assert result.shared == 4 and not (dest / "iter_1").exists()
    assert restored(dest, tmp_path / "fresh") == dpo.read_bytes()


def test_a_dpo_adapter_peft_concatenated_is_stacked_and_loads_back(tmp_path: Path) -> None:
    """The real thing: two PEFT LoRAs on a tiny Llama joined by train.dpo.concat_adapters
    (float32, rounded to 16 bits by the archive) come back as the same rounded weights."""
    from peft import LoraConfig, get_peft_model
    from transformers import LlamaConfig, LlamaForCausalLM

    from mctsep.train.dpo import concat_adapters

    torch.manual_seed(0)
    base = tmp_path / "base"
    LlamaForCausalLM(LlamaConfig(vocab_size=64, hidden_size=32, intermediate_size=64,
                                 num_hidden_layers=1, num_attention_heads=4,
                                 num_key_value_heads=2)).save_pretrained(base)
    run = tmp_path / "run"
    folders = run / "iter_1" / "adapter_sft", tmp_path / "delta"
    for seed, folder in enumerate(folders):
        torch.manual_seed(seed + 1)
        model = get_peft_model(LlamaForCausalLM.from_pretrained(base),
                               LoraConfig(r=4, lora_alpha=8, target_modules=["q_proj", "v_proj"],
                                          init_lora_weights=False))
        model.save_pretrained(folder)
    concat_adapters(base, torch.float32, folders[0], folders[1], run / "iter_1" / "adapter")
    (run / "config.yaml").write_text("env: {name: generated}\n")
    whole = load_file(str(run / "iter_1" / "adapter" / "adapter_model.safetensors"))
    assert next(iter(whole.values())).dtype == torch.float32
    dest = tmp_path / "archive"
    pack(run, dest)
    entry = dpo_entry(dest)
    assert str(entry["stacked_on"]).startswith("iter_1/adapter_sft/") and entry["rounded_to"]
    fresh = tmp_path / "fresh"
    unpack(dest, fresh)
    back = load_file(str(fresh / "iter_1" / "adapter" / "adapter_model.safetensors"))
    assert set(back) == set(whole)
    for name, tensor in whole.items():  # as a whole 16-bit copy would restore it
        assert torch.equal(back[name], tensor.to(torch.float16).to(torch.float32)), name
    assert os.path.getsize(dest / "iter_1" / "adapter" / TAIL_FILE) < sum(
        t.numel() * 2 for t in whole.values())
