import pytest
from pydantic import ValidationError

from mctsep.config import TRAIN_PRESETS, ConfigError, TrainConfig, train_preset


def test_paper_defaults():
    c = TrainConfig()
    assert (c.lora_rank, c.learning_rate, c.lr_scheduler, c.epochs) == (16, 5e-5, "cosine", 2.0)
    assert (c.batch_size, c.grad_accum, c.max_length) == (1, 8, 2048)
    assert (c.beta, c.loss_type, c.reference) == (0.5, "sigmoid", "base")


@pytest.mark.parametrize("name", sorted(TRAIN_PRESETS))
def test_presets_validate(name):
    assert isinstance(train_preset(name), TrainConfig)


def test_unknown_key_and_preset():
    with pytest.raises(ValidationError):
        TrainConfig(lora_rnk=8)
    with pytest.raises(ConfigError, match="unknown train preset"):
        train_preset("gpu-cluster")
