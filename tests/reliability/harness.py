"""Running the real command line in a subprocess, and comparing what two runs left on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def mctsep(
    *args: str, kill_at: str | None = None, timeout: float = 600
) -> subprocess.CompletedProcess:
    """``mctsep ARGS`` in a fresh process (with the test environment 'fake' registered)."""
    env = {k: v for k, v in os.environ.items() if k != "MCTSEP_KILL_AT"}
    if kill_at:
        env["MCTSEP_KILL_AT"] = kill_at
    env["COLUMNS"] = "200"  # one-line messages stay one line whatever the terminal
    return subprocess.run(
        [sys.executable, "-m", "tests.reliability.cli", *args], cwd=ROOT, env=env,
        capture_output=True, text=True, timeout=timeout,
    )


def error_lines(result: subprocess.CompletedProcess) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.startswith("error:")]


# Wall-clock seconds differ between any two runs; a resumed search marks the tasks it found
# done (summary.json: resumed, attempts 0). Everything else must not differ.
HOW_MADE = {"seconds", "resumed", "attempts"}


def _without_timing(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _without_timing(v) for k, v in value.items() if k not in HOW_MADE}
    if isinstance(value, list):
        return [_without_timing(v) for v in value]
    return value


def content(root: Path) -> dict[str, Any]:
    """What a run determines: trees, B, P, held-out split, evaluations, preference metrics.

    Paths to the run's own folder are written relative to it; timings are left out
    (``timings.json``: which stages ran, not their seconds); training logs (runtimes) and
    adapter configs (PEFT lists target modules in hash order) are compared by existence only,
    the adapter weights byte for byte.
    """
    out: dict[str, Any] = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if not path.is_file() or rel.startswith(("plots/", "trees/")) or rel in (
            "report.html", ".lock", "settings.json"
        ):
            continue
        if rel == "timings.json":  # wall times differ run to run; which stages ran must not
            out[rel] = list(json.loads(path.read_text()))
        elif path.name in ("training_log.json", "sft_log.json", "dpo_log.json",
                         "adapter_config.json", "README.md"):
            out[rel] = "exists"
        elif path.suffix == ".safetensors":
            out[rel] = path.read_bytes()
        elif path.suffix == ".jsonl":
            text = path.read_text().replace(str(root), "<run>")
            out[rel] = [_without_timing(json.loads(line)) for line in text.splitlines()]
        elif path.suffix == ".json":
            out[rel] = _without_timing(json.loads(path.read_text().replace(str(root), "<run>")))
        else:
            out[rel] = path.read_text().replace(str(root), "<run>")
    return out
