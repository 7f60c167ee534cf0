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


def test_paper_visual_is_the_papers_multi_modal_setting():
    """'unfreezing the vision tower during fine-tuning with a learning rate of 1e-4 and a batch
    size of 4 per device. For multi-modal DPO, only the backbone is fine-tuned, with the
    learning rate reduced to 5e-6'; rank 16, sigmoid, beta 0.5 in every setting."""
    c = train_preset("paper_visual")
    assert (c.learning_rate, c.dpo_learning_rate, c.batch_size) == (1e-4, 5e-6, 4)
    assert (c.vision_sft, c.vision_dpo) == (True, False)
    assert (c.lora_rank, c.loss_type, c.beta) == (16, "sigmoid", 0.5)
    assert (c.max_length, c.epochs, c.lr_scheduler) == (2048, 2.0, "cosine")  # not restated
    from mctsep.config import run_preset

    run = run_preset("paper_visual", "babyai")
    assert (run.policy.backend, run.env.mode, run.train) == ("vlm", "visual", c)
    assert (run.search.max_depth, run.search.width, run.search.simulations) == (10, 3, 3)
