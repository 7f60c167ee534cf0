"""The typed config tree (``schema``), presets (``presets``), YAML and ``--set`` (``loading``)."""

from mctsep.config.loading import apply_overrides, load_yaml, parse_override, read_yaml
from mctsep.config.presets import (
    RUN_PRESETS,
    SEARCH_PRESETS,
    TRAIN_PRESETS,
    demo_config,
    run_preset,
    search_preset,
    train_preset,
)
from mctsep.config.schema import (
    DEFAULT_MODEL,
    ConfigError,
    EnvConfig,
    HFConfig,
    LoopConfig,
    ParallelConfig,
    PolicyConfig,
    RunConfig,
    SearchConfig,
    Section,
    TrainConfig,
)

__all__ = [
    "DEFAULT_MODEL",
    "RUN_PRESETS",
    "SEARCH_PRESETS",
    "TRAIN_PRESETS",
    "ConfigError",
    "EnvConfig",
    "HFConfig",
    "LoopConfig",
    "ParallelConfig",
    "PolicyConfig",
    "RunConfig",
    "SearchConfig",
    "Section",
    "TrainConfig",
    "apply_overrides",
    "demo_config",
    "load_yaml",
    "parse_override",
    "read_yaml",
    "run_preset",
    "search_preset",
    "train_preset",
]
