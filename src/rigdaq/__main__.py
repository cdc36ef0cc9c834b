"""``python -m rigdaq``: the rigdaq command line (see :mod:`rigdaq.cli`)."""

import sys

from rigdaq.cli import main

sys.exit(main())
