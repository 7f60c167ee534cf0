"""Frames (RGB images of a visual environment's observations) named by content and kept as PNG.

Why by content: a search visits the same view from many nodes (turning left then right shows
the frame it started from), and B's rows share their states' frames; a file named by the hash
of its pixels is written once and referenced from everywhere (trees, rows, report pages), and
two machines name the same frame alike. The hash is of the pixels, not of the PNG bytes, so a
frame read back from its file (PNG is lossless) has the name it was written under.

Why PNG files beside the JSON, not inside it: a 224 x 224 frame is 150 KB of pixels, 1-3 KB as
PNG; trees and rows stay readable text, and a browser shows the files as they are.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

SUFFIX = ".png"


def pixels(frame: Any) -> np.ndarray:
    """``frame`` (an H x W x C array or a PIL image) as a contiguous uint8 array."""
    array = np.ascontiguousarray(np.asarray(frame))
    if array.dtype != np.uint8:
        raise ValueError(f"a frame is uint8 pixels, got {array.dtype}")
    return array


def frame_sha(frame: Any) -> str:
    """The frame's name: 32 hex digits of the SHA-256 of its shape and pixels."""
    array = pixels(frame)
    digest = hashlib.sha256(f"{array.shape}".encode())
    digest.update(array.tobytes())
    return digest.hexdigest()[:32]


class FrameStore:
    """A folder of ``<sha>.png`` files: ``put`` writes a frame once, ``get`` reads one back
    (the last ``keep`` read are remembered: the states of one tree share their frames)."""

    def __init__(self, folder: Path, keep: int = 256) -> None:
        self.folder = Path(folder)
        self._keep = keep
        self._read: OrderedDict[str, np.ndarray] = OrderedDict()

    def path(self, sha: str) -> Path:
        return self.folder / f"{sha}{SUFFIX}"

    def put(self, frame: Any, sha: str | None = None) -> Path:
        """The file of ``frame`` (``sha``: its name, where the caller knows it), written
        atomically if it is not there yet."""
        sha = sha or frame_sha(frame)
        path = self.path(sha)
        if not path.exists():
            from PIL import Image

            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{sha}.", suffix=".tmp", dir=self.folder)
            try:
                with os.fdopen(fd, "wb") as fh:
                    Image.fromarray(pixels(frame)).save(fh, format="PNG")
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        return path

    def get(self, sha: str) -> np.ndarray:
        """The pixels of frame ``sha`` (FileNotFoundError names the missing file)."""
        found = self._read.get(sha)
        if found is not None:
            self._read.move_to_end(sha)
            return found
        found = read_frame(self.path(sha))
        self._read[sha] = found
        while len(self._read) > self._keep:
            self._read.popitem(last=False)
        return found


def read_frame(path: Path) -> np.ndarray:
    """A PNG frame's pixels, RGB (H x W x 3 uint8)."""
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))
