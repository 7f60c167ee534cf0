"""Shared fixtures. ALFWorld tests run on the real games under $ALFWORLD_DATA, WebShop tests on
the real products under $WEBSHOP_DATA.

Without the data they skip on a developer's machine, but fail where MCTSEP_REQUIRE_ALFWORLD=1 /
MCTSEP_REQUIRE_WEBSHOP=1 (CI sets both), so a CI run can never pass by skipping the real-engine
tests.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch
from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
from transformers import PreTrainedTokenizerFast

from tests.policy.helpers import CHATML, CORPUS, tiny_llama

# dtype 'auto' infers in bfloat16 on a CPU with bf16 kernels (AVX512-BF16 / AMX), which the
# machines these tests run on sometimes have: every test process, and every process it starts
# (Ray workers, CLI subprocesses), sees a CPU without them, so that results compare within
# float32 tolerances everywhere (core/machine.py's override; test_machine passes flags itself).
os.environ["MCTSEP_CPU_BF16"] = "0"


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tests run small matmuls: thread hand-offs cost more than they save on 2 busy cores."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def alfworld_data() -> Path:
    raw = os.environ.get("ALFWORLD_DATA")
    if raw and (Path(raw) / "json_2.1.1").is_dir():
        return Path(raw)
    msg = "ALFWORLD_DATA is not set to an unpacked ALFWorld folder (./dev.sh test sets it)"
    if os.environ.get("MCTSEP_REQUIRE_ALFWORLD") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def webshop_data() -> Path:
    """WebShop's small set in the official layout (./dev.sh lays it out from ../shared/webshop)."""
    raw = os.environ.get("WEBSHOP_DATA")
    if raw and (Path(raw) / "data" / "items_shuffle_1000.json").is_file():
        return Path(raw)
    msg = "WEBSHOP_DATA is not set to a WebShop data folder (./dev.sh test sets it)"
    if os.environ.get("MCTSEP_REQUIRE_WEBSHOP") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def alfworld_tasks(alfworld_data: Path):
    from mctsep.envs.alfworld import AlfworldTasks

    return AlfworldTasks(alfworld_data)


@pytest.fixture(scope="session")
def alfworld_env():
    """One engine for the session: loading the engine library is the expensive part."""
    from mctsep.envs.alfworld import AlfworldEnv

    return AlfworldEnv()


def build_tokenizer() -> PreTrainedTokenizerFast:
    backend = Tokenizer(models.BPE())
    backend.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    backend.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=1000,
        special_tokens=["<|endoftext|>", "<|im_start|>", "<|im_end|>"],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
    )
    backend.train_from_iterator(CORPUS * 3, trainer=trainer)
    tok = PreTrainedTokenizerFast(
        tokenizer_object=backend, eos_token="<|im_end|>", pad_token="<|endoftext|>"
    )
    tok.chat_template = CHATML
    return tok


@pytest.fixture(scope="session")
def tiny_tokenizer() -> PreTrainedTokenizerFast:
    return build_tokenizer()


@pytest.fixture(scope="session")
def base_model(tmp_path_factory: pytest.TempPathFactory, tiny_tokenizer) -> Path:
    """A local HF folder (config, safetensors, tokenizer) holding the tiny random Llama."""
    folder = tmp_path_factory.mktemp("base") / "tiny-llama"
    tiny_llama(len(tiny_tokenizer)).save_pretrained(folder)
    tiny_tokenizer.save_pretrained(folder)
    return folder


@pytest.fixture(scope="session")
def tiny_vlm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A local model folder holding a tiny random Qwen2-VL and its processor (tests/tiny_vlm.py)."""
    from tests.tiny_vlm import build_tiny_vlm

    return build_tiny_vlm(tmp_path_factory.mktemp("vlm") / "tiny-qwen2-vl")
