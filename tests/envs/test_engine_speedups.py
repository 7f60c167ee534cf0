"""The memoised grammar must print exactly what textworld's own grammar prints."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.alfworld

# Plays seeded random walks and prints every observation and admissible-command list as JSON.
WALKER = r"""
import json, random, sys
from mctsep.envs.alfworld import AlfworldEnv, AlfworldTasks
tasks = AlfworldTasks().tasks("valid_seen")
env, rng, out = AlfworldEnv(max_steps=1000), random.Random(3), []
for task in tasks[::35]:
    out.append(env.reset(task))
    for _ in range(20):
        out.append(env.actions())
        out.append(env.step(rng.choice(env.actions())).observation)
print(json.dumps(out))
"""


def walk(speedups: str, data) -> list:
    env = {**os.environ, "MCTSEP_ENGINE_SPEEDUPS": speedups, "ALFWORLD_DATA": str(data)}
    proc = subprocess.run(
        [sys.executable, "-c", WALKER], capture_output=True, text=True, env=env, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def test_patched_grammar_prints_the_same_text(alfworld_data) -> None:
    fast, reference = walk("1", alfworld_data), walk("0", alfworld_data)
    assert len(fast) == len(reference) > 150
    for i, (a, b) in enumerate(zip(fast, reference, strict=True)):
        assert a == b, f"item {i} differs"
