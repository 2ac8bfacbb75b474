"""``python -m agents.cli``: the ``pendubot`` command line."""

import sys

from agents.cli import main

sys.exit(main())
