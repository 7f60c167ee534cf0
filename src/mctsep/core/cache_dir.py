"""Where mctsep keeps what it derives once and reuses (the converted default model, adapters
unpacked from archives): one function, so every user of the cache agrees on the folder."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """``$MCTSEP_CACHE``, else ``${XDG_CACHE_HOME:-~/.cache}/mctsep``."""
    if os.environ.get("MCTSEP_CACHE"):
        return Path(os.environ["MCTSEP_CACHE"]).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME") or "~/.cache"
    return Path(xdg).expanduser() / "mctsep"
