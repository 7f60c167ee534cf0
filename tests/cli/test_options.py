"""The options every command shares (``cli.options.build_config``): an adapter inside a
committed archive stays the path given in the config and loads as the policy's."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.archive import pack
from mctsep.cli.options import build_config
from mctsep.policy.factory import make_policy


@pytest.mark.slow
def test_an_archived_adapter_loads_as_the_policys(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from peft import LoraConfig, get_peft_model
    from transformers import AutoModelForCausalLM

    monkeypatch.setenv("MCTSEP_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    model = AutoModelForCausalLM.from_pretrained(base_model)
    base_q = model.model.layers[0].self_attn.q_proj.weight.detach().clone()
    # init_lora_weights=False: B is random, not zero, so the adapter changes the weights
    lora = get_peft_model(model, LoraConfig(r=2, target_modules=["q_proj", "v_proj"],
                                            init_lora_weights=False))
    lora.save_pretrained(run / "iter_0" / "adapter")
    pack(run, tmp_path / "archive")
    archived = tmp_path / "archive" / "iter_0" / "adapter"
    cfg = build_config(None, "tiny", [], flags={"policy.model": str(base_model),
                                                "policy.adapter": str(archived)})
    assert cfg.policy.adapter == str(archived)  # the path given, what configs and results record
    policy = make_policy(cfg.policy)  # PEFT reads the archive's copy unpacked into the cache
    assert [p.parent for p in (tmp_path / "cache" / "adapters").iterdir()] == [
        tmp_path / "cache" / "adapters"]
    q = next(p for n, p in policy.model.named_parameters()
             if "layers.0.self_attn.q_proj" in n and "lora" not in n and n.endswith("weight"))
    lora_params = [n for n, _ in policy.model.named_parameters() if "lora_" in n]
    assert lora_params or not q.detach().equal(base_q)  # the adapter on the model or merged in
