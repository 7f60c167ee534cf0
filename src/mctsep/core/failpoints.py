"""Named points where a test may kill this process, to prove that every stage resumes.

``MCTSEP_KILL_AT=name`` (or ``name#n``: the n-th time) makes ``reached(name)`` send SIGKILL to
its own process: no ``finally``, no atexit, no flush, exactly what a power cut or the kernel's
out-of-memory killer does. The reliability tests (tests/reliability/) kill ``mctsep run`` at each
point, resume it, and compare the finished folder with an uninterrupted run's.

Unset (always, outside those tests), ``reached`` is one dictionary lookup. Points, in the order a
run reaches them:

    stage.<name>.done       after a stage's last file (its marker) is written
    collect.task            after one task's tree, B and P are written
    eval.episode            after one episode file is written
    adapter.staged          a trainer's adapter complete in its temporary folder, not renamed
    adapter.saved           after a trainer renamed a complete adapter into ``.pending``
    adapter.logs            after a stage's logs and metrics, before the adapter's final rename
"""

from __future__ import annotations

import os
import signal

ENV = "MCTSEP_KILL_AT"
_hits: dict[str, int] = {}


def reached(name: str) -> None:
    """Die here if ``MCTSEP_KILL_AT`` names this point (and this is its n-th visit)."""
    spec = os.environ.get(ENV)
    if not spec:
        return
    point, _, nth = spec.partition("#")
    if point != name:
        return
    _hits[name] = _hits.get(name, 0) + 1
    if _hits[name] >= int(nth or 1):
        os.kill(os.getpid(), signal.SIGKILL)
