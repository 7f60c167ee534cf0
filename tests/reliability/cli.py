"""``python -m tests.reliability.cli ARGS``: the real ``mctsep`` command line, with the test
environment ``fake`` (tests/search/fakes.py) registered, as a plug-in environment would be."""

from __future__ import annotations

import tests.search.fakes  # noqa: F401  (registers the 'fake' environment)
from mctsep.cli.app import main

if __name__ == "__main__":
    raise SystemExit(main())
