"""A run that takes another run's phase 1 (``mctsep run --imitation-from``): the files come over
whole, from a folder or an archive, only when the settings phase 1 reads agree; a refused or
killed adoption leaves nothing behind, and a resumed run finishes it from the recorded source."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch
from safetensors.torch import save_file

from mctsep.adopt import ADOPTED, AdoptError, adopt_phase1, ignored, recorded_source
from mctsep.archive import pack
from mctsep.cli.app import main
from mctsep.cli.run_cmd import timings_table
from mctsep.config import EnvConfig, LoopConfig, PolicyConfig, RunConfig
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline, add_time, save_config
from mctsep.provenance import claim, run_settings
from tests.cli.test_run_cmd import rows

WEIGHTS = "adapter_model.safetensors"


def config(base_model: Path, **search: Any) -> RunConfig:
    cfg = RunConfig(env=EnvConfig(name="generated"), policy=PolicyConfig(model=str(base_model)),
                    loop=LoopConfig(iterations=0, eval_split="test", eval_limit=2))
    return cfg.model_copy(update={"search": cfg.search.model_copy(update=search)})


def finished_phase1(root: Path, cfg: RunConfig) -> RunLayout:
    """A run folder as `mctsep run` leaves it after phase 1 (its settings recorded by the real
    claim), with files whose bytes the adoption must carry over unchanged."""
    layout = RunLayout(root)
    with claim(root, "run", run_settings(cfg)):
        save_config(cfg, layout)
        layout.adapter(0).mkdir(parents=True)
        save_file({"lora_A": torch.full((2, 2), 0.5, dtype=torch.float16)},
                  str(layout.adapter(0) / WEIGHTS))
        (layout.iteration(0) / "expert_sft.jsonl").write_text('{"prompt": "p"}\n')
        (layout.eval(0) / "episodes").mkdir(parents=True)
        (layout.eval(0) / "episodes" / "a.json").write_text('{"task": "a"}')
        (layout.eval_base / "episodes").mkdir(parents=True)
        (layout.eval_base / "episodes" / "a.json").write_text('{"task": "a", "base": 1}')
        (layout.iteration(0) / ".adapter.pending").mkdir()  # someone's half-work: not copied
        add_time(layout, "expert SFT", 600.0)
        add_time(layout, "eval: after expert SFT", 120.0)
        add_time(layout, "iteration 1: search", 999.0)  # not phase 1: never adopted
    return layout


def test_phase1_comes_over_whole_from_a_folder_or_an_archive(
    base_model: Path, tmp_path: Path
) -> None:
    src = finished_phase1(tmp_path / "src", config(base_model))
    archive = tmp_path / "archive"
    pack(src.root, archive)
    new = config(base_model, skip_idle=True, c_puct=2.0)  # the search alone differs
    for name, source in (("from_folder", src.root), ("from_archive", archive)):
        root, said = tmp_path / name, []
        assert adopt_phase1(source, root, new, say=said.append)
        layout = RunLayout(root)
        for rel in ("iter_0/adapter/" + WEIGHTS, "iter_0/expert_sft.jsonl",
                    "iter_0/eval/episodes/a.json", "eval_base/episodes/a.json"):
            assert (root / rel).read_bytes() == (src.root / rel).read_bytes(), (name, rel)
        assert not (layout.iteration(0) / ".adapter.pending").exists()
        assert not list(root.glob(".*tmp"))  # the staging folder is gone
        assert recorded_source(root) == source
        record = json.loads((root / ADOPTED).read_text())
        assert record["seconds"] == {"expert SFT": 600.0, "eval: after expert SFT": 120.0}
        assert "eval: base model" in record["stages"] and said[0].startswith("phase 1 adopted")
        assert not adopt_phase1(source, root, new)  # done: a second call changes nothing
        # the stages found done add ~0 s here; the table shows the source's time, marked
        add_time(layout, "expert SFT", 0.1)
        add_time(layout, "iteration 1: search", 60.0)
        table = rows(timings_table(root))
        assert table[0] == {"stage": f"expert SFT (adopted from {source})", "minutes": "10.0"}
        assert table[1] == {"stage": "iteration 1: search", "minutes": "1.0"}


@pytest.mark.parametrize(("train", "key"), [({"learning_rate": 1e-3}, "train.learning_rate"),
                                            ({"lora_rank": 8}, "train.lora_rank")])
def test_a_source_trained_otherwise_is_refused_naming_the_key_and_leaves_nothing(
    base_model: Path, tmp_path: Path, train: dict[str, Any], key: str
) -> None:
    src = finished_phase1(tmp_path / "src", config(base_model))
    cfg = config(base_model)
    other = cfg.model_copy(update={"train": cfg.train.model_copy(update=train)})
    root = tmp_path / "new"
    root.mkdir()
    with pytest.raises(AdoptError, match=rf"made with {key}=.*run it anew"):
        adopt_phase1(src.root, root, other)
    assert list(root.iterdir()) == []


def test_a_source_without_a_finished_expert_sft_or_settings_is_refused(
    base_model: Path, tmp_path: Path
) -> None:
    src = finished_phase1(tmp_path / "src", config(base_model))
    (src.root / "settings.json").unlink()
    with pytest.raises(AdoptError, match="records no settings.json"):
        adopt_phase1(src.root, tmp_path / "a", config(base_model))
    src = finished_phase1(tmp_path / "src2", config(base_model))
    (src.adapter(0) / WEIGHTS).unlink()
    src.adapter(0).rmdir()
    with pytest.raises(AdoptError, match=r"no finished expert SFT \(iter_0/adapter\)"):
        adopt_phase1(src.root, tmp_path / "b", config(base_model))
    with pytest.raises(AdoptError, match="no such run folder or archive"):
        adopt_phase1(tmp_path / "nowhere", tmp_path / "c", config(base_model))
    assert not (tmp_path / "a" / "iter_0").exists() and not (tmp_path / "b" / ADOPTED).exists()


def test_a_run_that_began_its_own_phase_1_adopts_none(base_model: Path, tmp_path: Path) -> None:
    src = finished_phase1(tmp_path / "src", config(base_model))
    root = tmp_path / "new"
    (root / "iter_0").mkdir(parents=True)
    (root / "iter_0" / "expert_sft.jsonl").write_text("{}\n")
    with pytest.raises(AdoptError, match="began its own phase 1"):
        adopt_phase1(src.root, root, config(base_model))


def test_the_pipeline_adopts_first_and_a_resumed_run_finishes_a_killed_adoption(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    src = finished_phase1(tmp_path / "src", config(base_model))
    cfg = config(base_model, skip_idle=True)
    ran: list[str] = []
    monkeypatch.setattr(Pipeline, "stage", lambda _self, name, *_a: ran.append(name))
    root = tmp_path / "new"
    Pipeline(cfg, root, imitation_from=src.root).run()
    expert = (src.adapter(0) / WEIGHTS).read_bytes()
    assert (RunLayout(root).adapter(0) / WEIGHTS).read_bytes() == expert
    assert ran[:2] == ["D_expert", "eval: base model"]  # the stages then find their files
    # killed after adopted.json was written, before iter_0 was renamed into place
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / ADOPTED).write_text(json.dumps({"source": str(src.root), "stages": [],
                                              "seconds": {}}))
    Pipeline(cfg, killed).run()  # a resume: no imitation_from given
    assert (RunLayout(killed).adapter(0) / WEIGHTS).read_bytes() == expert


def test_the_keys_phase_1_reads_are_compared_and_the_searchs_are_not() -> None:
    assert ignored("search.c_puct") and ignored("search.skip_idle") and ignored("parallel.workers")
    assert ignored("train.beta") and ignored("loop.search_tasks")
    for key in ("search.exclude_actions", "train.learning_rate", "train.max_length",
                "loop.expert_tasks", "loop.eval_limit", "policy.action_score", "env.max_steps",
                "loop.search_splitting"):  # a key added later is compared unless listed
        assert not ignored(key), key


def test_resume_with_imitation_from_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--resume", str(tmp_path), "--imitation-from", str(tmp_path)]) != 0
    assert "--imitation-from starts a new run" in capsys.readouterr().err
