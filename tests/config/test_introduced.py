"""config.loading.INTRODUCED: every config key added since the oldest committed run folder has
the value that reproduces what that folder's writer did, or the folder cannot be resumed."""

from __future__ import annotations

from pathlib import Path

from mctsep.config import RunConfig
from mctsep.config.loading import INTRODUCED
from mctsep.core.folder import difference, flatten, read_settings

# the oldest run whose settings.json is committed (2026-12-17, before WebShop and the vlm backend)
OLD_RUN = Path(__file__).parents[2] / "results" / "2026-12-17-pair-rule" / "run_fp32"


def _recorded() -> dict:
    return read_settings(OLD_RUN)["settings"]


def test_every_key_added_since_an_old_run_has_an_implied_value(monkeypatch) -> None:
    import mctsep.policy.factory as factory
    import mctsep.provenance as provenance

    # the data version and the weights' digests need the data and the model: not what is tested
    monkeypatch.setattr(provenance, "data_settings",
                        lambda cfg: {"name": cfg.env.name, "version": "v", "mode": None})
    monkeypatch.setattr(factory, "policy_identity", lambda cfg: {"model": "m"})
    now = flatten(provenance.run_settings(RunConfig()))
    added = {k for k in now if k not in _recorded()}
    assert added - set(INTRODUCED) == set(), "add these keys to config.loading.INTRODUCED"


def test_the_implied_values_reproduce_the_old_folders_behaviour() -> None:
    recorded = _recorded()
    assert "loop.eval_base_last" not in recorded
    assert difference(recorded, {**recorded, "loop.eval_base_last": False}, INTRODUCED) == []
    # a value the old writer could not have had is still a difference
    assert difference(recorded, {**recorded, "loop.eval_base_last": True}, INTRODUCED) == [
        "loop.eval_base_last=false (now true)"]
