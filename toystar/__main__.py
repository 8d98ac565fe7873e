import sys

from toystar.cli import entry

sys.exit(entry())
