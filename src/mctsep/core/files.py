"""Reading the JSON and JSON-lines files a user hands us, with errors that name file and line.

``json.loads`` on a damaged file raises ``JSONDecodeError`` (or ``UnicodeDecodeError`` on a file
that is not UTF-8) with no file name: a traceback that says neither what broke nor what to do.
These readers turn both into a ``DataError`` naming the file, the line and the fix.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

from mctsep.core.errors import UserError


class DataError(UserError):
    """A file that does not hold what it should (not UTF-8, not JSON, the wrong shape)."""


def _text(path: Path) -> str:
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as fh:
                return fh.read()
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path} is not UTF-8 text (byte {exc.start}): pass the file mctsep "
                        "wrote, or re-save it as UTF-8") from exc
    except (EOFError, gzip.BadGzipFile) as exc:
        raise DataError(f"{path} is a damaged gzip file ({exc}): pass an intact copy") from exc


def read_json(path: Path, expect: type = object, fix: str = "pass the file mctsep wrote") -> Any:
    """The JSON value in ``path``; ``expect`` (dict, list) checks its type."""
    path = Path(path)
    try:
        value = json.loads(_text(path))
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}:{exc.lineno}: not JSON ({exc.msg}; truncated or edited?): "
                        f"{fix}") from exc
    if expect is not object and not isinstance(value, expect):
        raise DataError(f"{path} holds a JSON {type(value).__name__}, not a "
                        f"{expect.__name__}: {fix}")
    return value


def read_jsonl(path: Path, fix: str = "pass the file mctsep wrote") -> list[dict[str, Any]]:
    """The rows (JSON objects) of a JSON-lines file, ``.gz`` too; blank lines are skipped."""
    path = Path(path)
    rows = []
    for number, line in enumerate(_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}:{number}: not a JSON line ({exc.msg}; truncated or "
                            f"edited?): {fix}") from exc
        if not isinstance(row, dict):
            raise DataError(f"{path}:{number}: a JSON {type(row).__name__}, not an object "
                            f"(one row per line): {fix}")
        rows.append(row)
    return rows
