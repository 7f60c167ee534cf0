"""The one place that turns a ``PolicyConfig`` into a policy: ``policy.backend`` picks the package.

A backend is a package under ``policy/backends/`` with a ``from_config(PolicyConfig)``
constructor; adding one is that package plus one line in ``BACKENDS``. Backends are imported
only when chosen, so a CPU machine never imports a GPU backend's libraries.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from mctsep.config import PolicyConfig
from mctsep.core.errors import ConfigError
from mctsep.policy.base import Policy, PolicyError
from mctsep.policy.prompts import PromptRenderer

# backend name -> "module:Class" whose ``from_config(PolicyConfig)`` builds the policy
BACKENDS: dict[str, str] = {
    "hf": "mctsep.policy.backends.hf.policy:HFPolicy",
    "vlm": "mctsep.policy.backends.vlm.policy:VLMPolicy",
}


def backend_class(name: str) -> type:
    try:
        module, cls = BACKENDS[name].split(":")
    except KeyError:
        raise ConfigError(
            f"unknown policy backend '{name}': set policy.backend to one of {', '.join(BACKENDS)}"
        ) from None
    return getattr(importlib.import_module(module), cls)


def policy_identity(cfg: PolicyConfig) -> dict[str, str | None]:
    """Digests of the weights ``cfg`` names (model, adapter, ...), the same on every machine.

    A backend without an ``identity`` classmethod is identified by its config alone.
    """
    cls = backend_class(cfg.backend)
    identity = getattr(cls, "identity", None)
    return identity(cfg) if identity is not None else {}


def model_path(cfg: PolicyConfig) -> Path:
    """The local folder of ``cfg``'s base model, as its backend finds it (the hf backend's
    default SmolLM2 where ``policy.model`` is None; the vlm backend needs one): what training
    fine-tunes."""
    return backend_class(cfg.backend).model_path(cfg)


def prompt_renderer(cfg: PolicyConfig) -> PromptRenderer:
    """The renderer of ``cfg``'s prompts (its tokenizer, no weights), for training rows that
    must match what the policy sees (``policy.history_tokens``)."""
    cls = backend_class(cfg.backend)
    if not hasattr(cls, "renderer"):
        raise PolicyError(f"policy.backend={cfg.backend} cannot render prompts without its "
                          "model: leave policy.history_tokens unset")
    return cls.renderer(cfg)


def make_policy(cfg: PolicyConfig) -> Policy:
    """The acting policy of ``cfg`` (model, adapter, device, dtype, prompts) on its backend."""
    return backend_class(cfg.backend).from_config(cfg)
