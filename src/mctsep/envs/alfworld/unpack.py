"""Unpacking the ALFWorld archives into a writable cache, once.

The archives live in a read-only folder (../shared/alfworld in CI); the engine needs plain files.
A marker file records which archives (name, size, mtime) an unpack came from, so a second call is
a no-op and a changed archive is unpacked again. Each archive is extracted into a temporary
sibling folder and moved into place, so an interrupted unpack never leaves a half-written split.
"""

from __future__ import annotations

import json
import shutil
import tarfile
import tempfile
from pathlib import Path

from mctsep.core.atomic import write_json
from mctsep.envs.alfworld.tasks import GAMES_DIR
from mctsep.envs.base import EnvError

MARKER = ".mctsep-unpacked.json"


def _fingerprint(archive: Path) -> dict[str, int]:
    st = archive.stat()
    return {"size": st.st_size, "mtime": int(st.st_mtime)}


def unpack_alfworld(source: Path, dest: Path) -> list[str]:
    """Extract every ``*.tar.xz`` of ``source`` into ``dest``; return the archives extracted."""
    archives = sorted(source.glob("*.tar.xz"))
    if not archives:
        raise EnvError(
            f"no ALFWorld archives (*.tar.xz) in {source}: pass the folder that holds "
            "train.tar.xz, valid_seen.tar.xz, ..."
        )
    dest.mkdir(parents=True, exist_ok=True)
    marker = dest / MARKER
    done: dict[str, dict[str, int]] = json.loads(marker.read_text()) if marker.exists() else {}
    extracted = []
    for archive in archives:
        if done.get(archive.name) == _fingerprint(archive):
            continue
        with tempfile.TemporaryDirectory(dir=dest, prefix=".unpack-") as tmp:
            with tarfile.open(archive, "r:xz") as tar:
                tar.extractall(tmp, filter="data")
            for split_dir in (Path(tmp) / GAMES_DIR).iterdir():
                target = dest / GAMES_DIR / split_dir.name
                if target.exists():
                    shutil.rmtree(target)
                target.parent.mkdir(parents=True, exist_ok=True)
                split_dir.rename(target)
        done[archive.name] = _fingerprint(archive)
        write_json(marker, done, indent=1)
        extracted.append(archive.name)
    return extracted
