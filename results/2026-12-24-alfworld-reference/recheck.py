"""Re-evaluate a stage's archived adapter on a fresh clone and compare with the archived episodes.

    mctsep eval --config results/2026-12-24-alfworld-reference/run/config.yaml \
        --adapter results/2026-12-24-alfworld-reference/run/iter_0/adapter --limit 3 \
        --workers 1 --out /tmp/recheck
    python results/2026-12-24-alfworld-reference/recheck.py /tmp/recheck [iter_0/eval]

Prints, per re-played episode, whether its actions, steps and outcome equal the archived
episode's (issue #19: the adapters load and re-evaluate to the recorded numbers).
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

HERE = Path(__file__).parent / "run"


def main() -> int:
    replayed = Path(sys.argv[1])
    stage = sys.argv[2] if len(sys.argv) > 2 else "iter_0/eval"
    same = 0
    files = sorted((replayed / "episodes").glob("*.json"))
    for path in files:
        new = json.loads(path.read_text())
        old = json.loads(gzip.decompress((HERE / stage / "episodes" / f"{path.name}.gz")
                                         .read_bytes()))
        equal = all(new[k] == old[k] for k in ("actions", "steps", "won", "progress"))
        same += equal
        print(f"{'same' if equal else 'DIFFERENT'}: {path.stem} (won {new['won']}, "
              f"{new['steps']} steps)")
    print(f"{same} / {len(files)} episodes equal the archived ones")
    return 0 if files and same == len(files) else 1


if __name__ == "__main__":
    raise SystemExit(main())
