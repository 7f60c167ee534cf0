"""Unpacking the ALFWorld archives: once, atomically, and with a clear error on a wrong folder."""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

import pytest

from mctsep.envs.alfworld.unpack import unpack_alfworld
from mctsep.envs.base import EnvError


def make_archive(folder: Path, split: str, content: str) -> Path:
    path = folder / f"{split}.tar.xz"
    with tarfile.open(path, "w:xz") as tar:
        data = content.encode()
        name = f"json_2.1.1/{split}/pick_and_place_simple-A-None-B-1/t/game.tw-pddl"
        info = tarfile.TarInfo(name)
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    return path


def test_unpack_once_then_noop_then_again_when_archive_changes(tmp_path: Path) -> None:
    src, dest = tmp_path / "src", tmp_path / "dest"
    src.mkdir()
    make_archive(src, "valid_seen", "{}")
    assert unpack_alfworld(src, dest) == ["valid_seen.tar.xz"]
    game = next((dest / "json_2.1.1" / "valid_seen").rglob("game.tw-pddl"))
    assert game.read_text() == "{}"
    assert unpack_alfworld(src, dest) == []  # already there
    archive = make_archive(src, "valid_seen", '{"changed": 1}')
    archive.touch()
    assert unpack_alfworld(src, dest) == ["valid_seen.tar.xz"]
    assert game.read_text() == '{"changed": 1}'
    assert not list(dest.glob(".unpack-*"))  # no temporary folders left behind


def test_folder_without_archives_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(EnvError, match=r"no ALFWorld archives \(\*\.tar\.xz\) in"):
        unpack_alfworld(tmp_path, tmp_path / "dest")
