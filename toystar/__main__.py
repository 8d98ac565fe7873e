import sys

from toystar.cli import main

sys.exit(main())
