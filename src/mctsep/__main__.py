"""``python -m mctsep`` is the ``mctsep`` command."""

import sys

from mctsep.cli import main

sys.exit(main())
