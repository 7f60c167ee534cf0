"""Acceptance: the report and a tree page render in headless Chromium, offline, without errors.

Needs Debian's ``chromium`` (/usr/bin/chromium). Without it the tests skip on a developer's
machine but fail where MCTSEP_REQUIRE_CHROMIUM=1 (CI sets it), so CI cannot pass by skipping.
Every host name resolves to nothing (--host-resolver-rules), so a page that needed the network
would show broken images, which the page's own load check reports in ``data-images``.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mctsep.search.tree import Tree

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def chromium() -> Path:
    if CHROMIUM.is_file():
        return CHROMIUM
    msg = f"{CHROMIUM} not found (apt-get install -y chromium)"
    if os.environ.get("MCTSEP_REQUIRE_CHROMIUM") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


def browse(chromium: Path, url: str, profile: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [
        str(chromium), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", f"--user-data-dir={profile}", "--window-size=1200,900",
        "--host-resolver-rules=MAP * ~NOTFOUND", "--enable-logging=stderr", "--v=0", *args, url,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def console_errors(stderr: str) -> list[str]:
    """Chromium logs every console message and uncaught exception as a ':CONSOLE' line."""
    return [line for line in stderr.splitlines() if ":CONSOLE" in line or "Uncaught" in line]


def body_attrs(dom: str) -> dict[str, str]:
    tag = re.search(r"<body([^>]*)>", dom)
    assert tag, dom[:500]
    return dict(re.findall(r"([\w-]+)=\"([^\"]*)\"", tag.group(1)))


def assert_not_blank(png: Path) -> None:
    image = Image.open(png).convert("RGB")
    assert image.size == (1200, 900)
    pixels = np.asarray(image).reshape(-1, 3)
    colours = len(np.unique(pixels, axis=0))
    assert colours > 20, f"{png}: only {colours} colours"
    inked = float((pixels.min(axis=1) < 235).mean())
    assert inked > 0.025, f"{png}: {inked:.1%} non-white pixels"


@pytest.mark.parametrize("page", ["report.html", "trees/iter_1__fake__door.html"])
def test_page_renders_offline_without_errors(
    chromium: Path, built_run: Path, tmp_path: Path, page: str
) -> None:
    url = (built_run / page).as_uri()
    shot = tmp_path / "shot.png"
    done = browse(chromium, url, tmp_path / "profile", f"--screenshot={shot}")
    assert console_errors(done.stderr) == []
    assert_not_blank(shot)
    dom = browse(chromium, url, tmp_path / "profile", "--dump-dom")
    assert console_errors(dom.stderr) == []
    attrs = body_attrs(dom.stdout)
    assert attrs.get("data-ready") == "1", attrs  # the page's script ran to the end
    assert "data-errors" not in attrs, attrs
    assert attrs.get("data-images") == "ok", attrs  # every PNG loaded from disk


def test_a_node_link_opens_its_collapsed_branch(
    chromium: Path, built_run: Path, tmp_path: Path
) -> None:
    tree = Tree.load(built_run / "iter_1/search/trees/fake__door.json")
    target = max(tree.moves, key=lambda m: tree.nodes[m].depth)
    ancestors = tree.path(target)[:-1]
    assert tree.nodes[target].depth >= 3  # its parent starts closed (depth >= 2)
    url = (built_run / "trees/iter_1__fake__door.html").as_uri() + f"#n{target}"
    dom = browse(chromium, url, tmp_path / "profile", "--dump-dom").stdout
    opened = {int(i) for i in re.findall(r"<details[^>]* id=\"n(\d+)\"[^>]* open=\"\"", dom)}
    assert set(ancestors) <= opened, (ancestors, opened)
    assert body_attrs(dom).get("data-nodes") == str(len(tree.nodes))
