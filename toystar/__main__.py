"""``python -m toystar``: the command line (toystar/cli.py), as the ``toystar`` script runs it."""

import sys

from toystar.cli import entry

sys.exit(entry())
