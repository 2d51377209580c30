"""``python -m agents.cli``: the ``jerkadm`` command line."""

import sys

from .main import main

sys.exit(main())
