"""A few SFT steps on the real default model (SmolLM2-135M-Instruct), with the "cpu" preset."""

from __future__ import annotations

import pytest

from mctsep.config import train_preset
from mctsep.policy.backends.hf.loading import ensure_default_model, load_model
from mctsep.policy.base import PolicyError
from mctsep.train.sft import train_sft
from tests.train.conftest import sft_rows


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Overrides conftest's: a 135M model wants every core it can get."""
    yield


@pytest.mark.slow
def test_sft_steps_on_default_model(tmp_path):
    try:
        base = ensure_default_model()
    except PolicyError as exc:
        pytest.skip(str(exc))
    # one fixed batch of the two shortest rows (~300 tokens each), so the losses of the two
    # steps are comparable: ~1 minute on 2 busy cores
    config = train_preset("cpu", max_steps=2, batch_size=2, grad_accum=1, device="cpu",
                          warmup_ratio=0.0, lr_scheduler="constant")
    result = train_sft(None, sft_rows()[:2], tmp_path / "sft", config)
    assert len(result.losses) == 2
    assert result.losses[-1] < result.losses[0]
    loaded = load_model(base, result.adapter, device="cpu")  # the policy loader takes it
    assert loaded.adapter == result.adapter
