"""Frames named by their pixels and kept as PNG files: a frame read back has its name."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from mctsep.core.frames import FrameStore, frame_sha, read_frame
from tests.tiny_vlm import frames


def test_a_frame_is_named_by_its_pixels_whatever_holds_them(tmp_path) -> None:
    one, other = frames(2)
    assert frame_sha(one) == frame_sha(one.copy()) == frame_sha(Image.fromarray(one))
    assert frame_sha(one) != frame_sha(other)
    assert frame_sha(one) != frame_sha(one[:112])  # the shape is part of the name
    assert len(frame_sha(one)) == 32
    with pytest.raises(ValueError, match="uint8"):
        frame_sha(one.astype(np.float32))


def test_the_store_writes_each_frame_once_and_reads_it_back_exactly(tmp_path) -> None:
    store = FrameStore(tmp_path / "frames")
    one, other = frames(2)
    path = store.put(one)
    assert path == tmp_path / "frames" / f"{frame_sha(one)}.png"
    mtime = path.stat().st_mtime_ns
    assert store.put(one.copy()) == path and path.stat().st_mtime_ns == mtime  # not rewritten
    store.put(other)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == sorted(
        f"{frame_sha(f)}.png" for f in (one, other))  # no temporaries left
    back = FrameStore(tmp_path / "frames").get(frame_sha(one))
    assert np.array_equal(back, one) and frame_sha(back) == frame_sha(one)
    assert np.array_equal(read_frame(path), one)
    with pytest.raises(FileNotFoundError):
        store.get("0" * 32)
