"""An output folder that knows what made it, with one writer at a time.

Every command that writes a folder (search, eval, run) resumes what it finds there. That is only
safe when what it finds was made with the same settings, so the folder keeps them:

    <folder>/settings.json   {"kind": ..., "settings": {dotted key: value}} of the first writer
    <folder>/.lock           held (flock) while a process writes; .lock.owner names that process

A second writer, or a writer with other settings, is refused with one line naming the process or
the first differing setting and the fix. The lock is the kernel's (``filelock``): it dies with its
process, so a killed run leaves no stale lock, only a stale ``.lock.owner`` that the next writer
overwrites. (flock is unreliable on some network file systems; there, do not start two writers.)
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from mctsep.core.atomic import write_json
from mctsep.core.errors import UserError

SETTINGS_FILE = "settings.json"
LOCK_FILE = ".lock"
OWNER_FILE = ".lock.owner"


class FolderError(UserError):
    """An output folder that cannot be written, is being written, or holds other settings."""


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"search": {"width": 3}} -> {"search.width": 3}: differences then name the key."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{path}."))
        else:
            out[path] = list(value) if isinstance(value, tuple) else value
    return out


def ensure_writable(folder: Path, option: str = "--out") -> Path:
    """Create ``folder`` (and its parents) or say in one line why it cannot be written."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{option} {folder} is a file, not a folder: pass a folder path")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FolderError(f"{option} {folder} cannot be created ({exc.strerror}): pass a "
                          "folder you can write") from exc
    if not os.access(folder, os.W_OK | os.X_OK):
        raise FolderError(f"{option} {folder} is not writable: pass a folder you can write")
    return folder


def read_settings(folder: Path) -> dict[str, Any] | None:
    path = Path(folder) / SETTINGS_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {"kind": data["kind"], "settings": dict(data["settings"])}
    except (ValueError, KeyError, TypeError) as exc:
        raise FolderError(f"{path} is not a settings file mctsep wrote (damaged?): pass another "
                          "--out, or --force to start the folder over") from exc


def difference(
    recorded: Mapping[str, Any], now: Mapping[str, Any], implied: Mapping[str, Any] | None = None
) -> list[str]:
    """Each setting that differs, as 'key=recorded (now: value)', in key order. A key the
    recorded settings lack takes its ``implied`` value (keys added since, with the value that
    reproduces what the folder's writer did: ``config.loading.INTRODUCED``)."""
    implied = implied or {}
    recorded = {**{k: v for k, v in implied.items() if k in now}, **recorded}
    keys = sorted(set(recorded) | set(now))
    missing = "(unset)"
    return [
        f"{k}={json.dumps(recorded.get(k, missing))} (now {json.dumps(now.get(k, missing))})"
        for k in keys
        if recorded.get(k, missing) != now.get(k, missing)
    ]


def _owner() -> dict[str, Any]:
    return {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}


def _describe_owner(folder: Path) -> str:
    try:
        owner = json.loads((folder / OWNER_FILE).read_text())
        return f"process {owner['pid']} on {owner['host']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def is_temporary(path: Path) -> bool:
    """A file or folder mctsep writes before renaming it into place (core.atomic,
    train.output.staged_dir): ``.<name>.<random>.tmp`` or ``.<name>.old-<pid>``."""
    return path.name.startswith(".") and (path.name.endswith(".tmp") or ".old-" in path.name)


def clean_temporaries(folder: Path) -> list[Path]:
    """Remove what killed writers left half-written under ``folder``; only its lock holder may."""
    stale = [p for p in Path(folder).rglob(".*") if is_temporary(p)]
    for path in sorted(stale, key=lambda p: len(p.parts)):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return stale


def _clear(folder: Path) -> None:
    """Everything in ``folder`` but the lock this process holds."""
    for item in folder.iterdir():
        if item.name in (LOCK_FILE, OWNER_FILE):
            continue
        if item.is_dir() and not item.is_symlink():
            shutil.rmtree(item)
        else:
            item.unlink()


@contextmanager
def claim(
    folder: Path,
    kind: str,
    settings: Mapping[str, Any],
    force: bool = False,
    option: str = "--out",
    implied: Mapping[str, Any] | None = None,
) -> Iterator[Path]:
    """Hold ``folder`` for writing with ``settings``; refuse other settings or a second writer.

    A folder that holds files but no settings.json (written before mctsep recorded settings) is
    adopted: its settings are recorded now. ``force`` empties the folder first. Temporaries a
    killed writer left are removed. ``implied``: the value of each key a recorded folder lacks
    (``difference``).
    """
    folder = ensure_writable(folder, option)
    settings = flatten(settings)
    lock = FileLock(str(folder / LOCK_FILE), timeout=0)
    try:
        lock.acquire()
    except Timeout as exc:
        raise FolderError(f"{option} {folder} is being written by {_describe_owner(folder)}: "
                          "wait for it to finish, or pass another --out") from exc
    try:
        write_json(folder / OWNER_FILE, _owner())
        if force:
            _clear(folder)
        clean_temporaries(folder)  # we hold the lock: no other writer is mid-way
        recorded = read_settings(folder)
        if recorded is not None:
            if recorded["kind"] != kind:
                raise FolderError(f"{option} {folder} holds the output of `mctsep "
                                  f"{recorded['kind']}`, not of `mctsep {kind}`: pass another "
                                  "--out")
            changed = difference(recorded["settings"], settings, implied)
            if changed:
                more = f" and {len(changed) - 1} more" if len(changed) > 1 else ""
                raise FolderError(f"{option} {folder} was made with {changed[0]}{more}: pass "
                                  "another --out, or --force to start it over")
        else:
            write_json(folder / SETTINGS_FILE, {"kind": kind, "settings": settings}, indent=1)
        yield folder
    finally:
        (folder / OWNER_FILE).unlink(missing_ok=True)
        lock.release()
