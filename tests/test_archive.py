"""mctsep.archive: a run folder packed small (gzip, 16-bit adapters) and unpacked exactly."""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from mctsep.archive import (
    MANIFEST,
    POINTER,
    ArchiveError,
    pack,
    recorded_run,
    remembered,
    round_adapter,
    tensor_dtypes,
    unpack,
)
from mctsep.cli.app import main


def adapter(folder: Path, dtype: torch.dtype = torch.float32) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    tensors = {"a.lora_A.weight": (torch.randn(4, 8) * 0.03).to(dtype),
               "a.lora_B.weight": (torch.randn(8, 4) * 1e-3).to(dtype),
               "steps": torch.arange(3)}
    path = folder / "adapter_model.safetensors"
    save_file(tensors, str(path), metadata={"format": "pt"})
    (folder / "adapter_config.json").write_text('{"r": 4}')
    return path


def make_run(root: Path) -> Path:
    (root / "iter_1" / "search" / "trees").mkdir(parents=True)
    (root / "config.yaml").write_text("env: {name: generated}\n")
    (root / "iter_1" / "search" / "dpo.jsonl").write_text('{"prompt": "p"}\n' * 50)
    (root / "iter_1" / "search" / "trees" / "t.json").write_text(json.dumps({"n": [1] * 500}))
    adapter(root / "iter_1" / "adapter")
    (root / ".lock").write_text("pid")  # hidden: never archived
    (root / "iter_1" / ".adapter_sft.pending").mkdir()
    (root / "iter_1" / ".adapter_sft.pending" / "half.bin").write_bytes(b"x")
    (root / "report.html").write_text("<html>")  # the report: drawn again, never archived
    (root / "plots").mkdir()
    (root / "plots" / "success.png").write_bytes(b"png")
    return root


def test_pack_gzips_json_rounds_adapters_and_skips_hidden_and_report(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    dest = tmp_path / "archive"
    result = pack(run, dest)
    assert result.written == 5 and result.unchanged == 0
    stored = sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file())
    assert stored == [MANIFEST, "config.yaml", "iter_1/adapter/adapter_config.json.gz",
                      "iter_1/adapter/adapter_model.safetensors",
                      "iter_1/search/dpo.jsonl.gz", "iter_1/search/trees/t.json.gz"]
    tree = dest / "iter_1/search/trees/t.json.gz"
    assert gzip.decompress(tree.read_bytes()) == (run / "iter_1/search/trees/t.json").read_bytes()
    assert tree.stat().st_size < (run / "iter_1/search/trees/t.json").stat().st_size / 5
    assert tensor_dtypes(dest / "iter_1/adapter/adapter_model.safetensors") == {"float16"}
    files = json.loads((dest / MANIFEST).read_text())["files"]
    assert files["iter_1/adapter/adapter_model.safetensors"]["rounded_to"] == "float16"
    assert recorded_run(dest) == run


def test_pack_is_incremental_and_drops_what_the_run_dropped(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    dest = tmp_path / "archive"
    pack(run, dest)
    again = pack(run, dest)
    assert (again.written, again.unchanged, again.removed) == (0, 5, 0)
    (run / "iter_1/search/dpo.jsonl").write_text('{"prompt": "q"}\n')
    (run / "iter_1/search/trees/t.json").unlink()
    third = pack(run, dest)
    assert (third.written, third.removed) == (1, 1)
    assert not (dest / "iter_1/search/trees/t.json.gz").exists()
    assert gzip.decompress((dest / "iter_1/search/dpo.jsonl.gz").read_bytes()) == \
        b'{"prompt": "q"}\n'


def test_same_run_packs_to_the_same_bytes(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    pack(run, tmp_path / "a")
    pack(run, tmp_path / "b")
    for name in ("iter_1/search/dpo.jsonl.gz", "iter_1/adapter/adapter_model.safetensors"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_unpack_restores_files_mtimes_and_the_trained_dtype(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    dest = tmp_path / "archive"
    pack(run, dest)
    fresh = tmp_path / "fresh"
    assert unpack(dest, fresh) == 5
    for rel in ("config.yaml", "iter_1/search/dpo.jsonl", "iter_1/search/trees/t.json"):
        assert (fresh / rel).read_bytes() == (run / rel).read_bytes()
        assert (fresh / rel).stat().st_mtime_ns == (run / rel).stat().st_mtime_ns
    assert not (fresh / ".lock").exists() and not (fresh / "report.html").exists()
    assert not (fresh / "plots").exists()
    original = load_file(str(run / "iter_1/adapter/adapter_model.safetensors"))
    restored = load_file(str(fresh / "iter_1/adapter/adapter_model.safetensors"))
    assert restored["a.lora_A.weight"].dtype == torch.float32  # as trained
    assert torch.equal(restored["a.lora_A.weight"], original["a.lora_A.weight"].half().float())
    assert torch.equal(restored["steps"], original["steps"])
    # packing the restored folder rewrites nothing: the mtimes came back with the files
    assert pack(fresh, dest).written == 0


def test_unpack_never_sets_a_newer_run_folder_back(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    dest = tmp_path / "archive"
    pack(run, dest)
    rows = run / "iter_1/search/dpo.jsonl"
    rows.write_text("newer\n")
    os.utime(rows, ns=(rows.stat().st_mtime_ns + 10**9,) * 2)
    unpack(dest, run)
    assert rows.read_text() == "newer\n"


def test_sixteen_bit_adapters_are_stored_bit_for_bit(tmp_path: Path) -> None:
    run = tmp_path / "run"
    path = adapter(run / "iter_0" / "adapter", torch.float16)
    dest = tmp_path / "archive"
    pack(run, dest)
    assert (dest / "iter_0/adapter/adapter_model.safetensors").read_bytes() == path.read_bytes()
    unpack(dest, tmp_path / "fresh")
    assert (tmp_path / "fresh/iter_0/adapter/adapter_model.safetensors").read_bytes() == \
        path.read_bytes()


def test_round_adapter_is_idempotent(tmp_path: Path) -> None:
    path = adapter(tmp_path / "adapter")
    assert round_adapter(tmp_path / "adapter", None) is False
    assert tensor_dtypes(path) == {"float32"}
    assert round_adapter(tmp_path / "adapter", "bfloat16") is True
    once = path.read_bytes()
    assert round_adapter(tmp_path / "adapter", "bfloat16") is False
    assert path.read_bytes() == once and tensor_dtypes(path) == {"bfloat16"}
    assert load_file(str(path))["steps"].dtype == torch.int64  # integers are left alone


def test_bad_folders_give_one_clear_error(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(ArchiveError, match="not an mctsep archive"):
        pack(run, other)
    with pytest.raises(ArchiveError, match="not an mctsep archive"):
        unpack(other, tmp_path / "x")
    with pytest.raises(ArchiveError, match="run folder not found"):
        pack(tmp_path / "missing", tmp_path / "archive")
    with pytest.raises(ArchiveError, match="float16 or bfloat16"):
        pack(run, tmp_path / "archive", adapter_dtype="int8")
    dest = tmp_path / "archive"
    pack(run, dest)
    (dest / "iter_1/search/dpo.jsonl.gz").unlink()
    with pytest.raises(ArchiveError, match="incomplete"):
        unpack(dest, tmp_path / "fresh")


def test_a_branch_packed_against_its_source_stores_only_what_differs(tmp_path: Path) -> None:
    source = tmp_path / "results" / "run"
    pack(make_run(tmp_path / "run"), source)
    branch = tmp_path / "branch"
    unpack(source, branch)  # as `mctsep branch` takes an archived source
    (branch / "iter_1" / "search" / "dpo.jsonl").write_text('{"prompt": "q"}\n' * 20)
    adapter(branch / "iter_1" / "adapter_sft", torch.float16)
    tree = branch / "iter_1" / "search" / "trees" / "t.json"  # same size and mtime, new content
    stamp = tree.stat().st_mtime_ns
    tree.write_text(tree.read_text().replace("1", "2"))
    os.utime(tree, ns=(stamp, stamp))
    dest = tmp_path / "results" / "branch"
    result = pack(branch, dest, base=source)
    # config.yaml and iter_1/adapter's two files come from the source's archive
    assert (result.written, result.shared) == (4, 3)
    assert not (dest / "config.yaml").exists()
    assert not (dest / "iter_1" / "adapter").exists()
    manifest = json.loads((dest / MANIFEST).read_text())
    assert manifest["format"] == 2 and manifest["base"] == "../run"
    assert manifest["files"]["config.yaml"]["archive"] == "../run"
    # unpacked, it is the branch; the shared adapter comes back as the source's does
    fresh, theirs = tmp_path / "fresh", tmp_path / "theirs"
    unpack(dest, fresh)
    unpack(source, theirs)
    for path in sorted(p for p in branch.rglob("*") if p.is_file()):  # unpacked: none hidden
        rel = path.relative_to(branch)
        want = path if rel.parts[:2] != ("iter_1", "adapter") else theirs / rel
        assert (fresh / rel).read_bytes() == want.read_bytes(), rel
    # packed again without --base: nothing written, the references kept
    again = pack(branch, dest)
    assert (again.written, again.unchanged, again.shared) == (0, 7, 0)
    assert json.loads((dest / MANIFEST).read_text())["base"] == "../run"
    # the base checked out without the shared file: the branch names what is missing
    (source / "config.yaml").unlink()
    with pytest.raises(ArchiveError, match="base archive it names"):
        unpack(dest, tmp_path / "other")
    with pytest.raises(ArchiveError, match="not an mctsep archive"):
        pack(branch, tmp_path / "elsewhere", base=branch)


def test_cli_pack_and_unpack(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = make_run(tmp_path / "run")
    dest = tmp_path / "archive"
    assert main(["archive", "pack", str(run), str(dest)]) == 0
    assert "5 files written" in capsys.readouterr().out
    assert main(["archive", "pack", str(run), str(tmp_path / "copy"), "--base", str(dest)]) == 0
    assert "0 files written" in (out := capsys.readouterr().out)
    assert "5 in the base archive" in out
    assert main(["archive", "unpack", str(dest), str(tmp_path / "fresh")]) == 0
    assert "mctsep run --resume" in capsys.readouterr().out
    assert (tmp_path / "fresh" / "config.yaml").is_file()
    assert main(["archive", "unpack", str(tmp_path / "run")]) == 2  # not an archive


def test_an_archived_adapter_is_unpacked_once_whole_into_the_cache(tmp_path: Path) -> None:
    from mctsep.archive import usable_adapter

    run = tmp_path / "run"
    weights = adapter(run / "iter_0" / "adapter", torch.float16)
    archive = tmp_path / "results" / "run"
    pack(run, archive)
    archived = archive / "iter_0" / "adapter"
    assert (archived / "adapter_config.json.gz").is_file()  # what PEFT cannot read
    cache = tmp_path / "cache"
    usable = usable_adapter(archived, cache)
    assert usable.parent == cache / "adapters" and not list(usable.parent.glob(".*"))
    assert (usable / "adapter_config.json").read_text() == '{"r": 4}'
    assert (usable / "adapter_model.safetensors").read_bytes() == weights.read_bytes()
    stamp = (usable / "adapter_model.safetensors").stat().st_mtime_ns
    assert usable_adapter(archived, cache) == usable  # once: the second call unpacks nothing
    assert (usable / "adapter_model.safetensors").stat().st_mtime_ns == stamp
    # a plain adapter folder, and a folder that is no adapter at all, are left as they are
    assert usable_adapter(run / "iter_0" / "adapter", cache) == run / "iter_0" / "adapter"
    assert usable_adapter(tmp_path / "nothing", cache) == tmp_path / "nothing"
    (archive / "iter_0" / "adapter" / "adapter_model.safetensors").unlink()
    with pytest.raises(ArchiveError, match="listed in ARCHIVE.json but missing"):
        usable_adapter(archived, tmp_path / "other_cache")


def test_a_folder_is_unpacked_whole_or_not_at_all_and_one_there_is_kept(tmp_path: Path) -> None:
    from mctsep.archive import unpack_folder

    run = tmp_path / "run"
    weights = adapter(run / "iter_0" / "adapter", torch.float16)
    archive = tmp_path / "results" / "run"
    pack(run, archive)
    dest = tmp_path / "demo" / "iter_0" / "adapter"  # its parent does not exist yet
    assert unpack_folder(archive, "iter_0/adapter", dest) == dest
    assert (dest / "adapter_model.safetensors").read_bytes() == weights.read_bytes()
    assert not [p for p in dest.parent.iterdir() if p.name.startswith(".")]  # no pending left
    (dest / "adapter_model.safetensors").write_bytes(b"mine")
    assert unpack_folder(archive, "iter_0/adapter", dest) == dest  # kept as it is, not redone
    assert (dest / "adapter_model.safetensors").read_bytes() == b"mine"
    (archive / "iter_0" / "adapter" / "adapter_model.safetensors").unlink()
    other = tmp_path / "other" / "adapter"
    with pytest.raises(ArchiveError):
        unpack_folder(archive, "iter_0/adapter", other)
    assert not other.exists()  # a failed unpack leaves no adapter folder behind
    assert not other.parent.exists() or not list(other.parent.iterdir())  # nor a pending one


def test_a_run_folder_remembers_the_archive_it_was_packed_into_or_unpacked_from(
    tmp_path: Path
) -> None:
    run, dest = make_run(tmp_path / "run"), tmp_path / "results" / "run"
    assert remembered(run) is None  # never archived
    pack(run, dest)
    assert remembered(run).resolve() == dest.resolve()  # type: ignore[union-attr]
    assert POINTER not in json.loads((dest / MANIFEST).read_text())["files"]  # hidden: not packed
    fresh = tmp_path / "fresh"
    unpack(dest, fresh)
    assert remembered(fresh).resolve() == dest.resolve()  # type: ignore[union-attr]
    picked = tmp_path / "picked"
    unpack(dest, picked, only="iter_1/adapter")  # the demo's pick of adapters: not a run
    assert remembered(picked) is None
    (dest / MANIFEST).unlink()  # the archive is gone: nothing to keep packing into
    assert remembered(run) is None


def test_a_run_resumed_in_place_keeps_packing_into_its_archive(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mctsep.cli import run_cmd
    from mctsep.config import EnvConfig, RunConfig
    from mctsep.core.layout import RunLayout
    from mctsep.pipeline import save_config

    run, dest = tmp_path / "run", tmp_path / "results" / "run"
    save_config(RunConfig(env=EnvConfig(name="generated")), RunLayout(run))
    pack(run, dest)
    got: dict[str, object] = {}
    monkeypatch.setattr(run_cmd, "execute", lambda _cfg, _root, **kw: got.update(kw))
    assert main(["run", "--resume", str(run)]) == 0
    assert Path(str(got["archive"])).resolve() == dest.resolve()
    assert "packing into" in capsys.readouterr().out
    other = tmp_path / "elsewhere"
    assert main(["run", "--resume", str(run), "--archive", str(other)]) == 0
    assert got["archive"] == other  # an explicit --archive wins
