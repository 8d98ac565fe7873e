#!/usr/bin/env python3
"""Initial conditions for the toy star, in the format of the course's mk_ini.py:
N particles uniform in a ball of radius R, each of mass M/N, at rest, written as
``random_distribution.dat`` (7 columns x y z vx vy vz m, numpy's %.18e, after one
comment line that records what made the file).

    python mk_ini.py                      # N = 1000, R = 0.75, M = 2, seed 42
    python mk_ini.py -N 100 --seed 7 --plot -o debug.dat
    python mk_ini.py --distribution lattice -o equilibrium.dat   # already on rho(r)
    python mk_ini.py --distribution profile --stretch 1.15       # the breathing mode

The course's script, kept where the sheet expects it; the generator itself is
toystar.tools.mkini, which an installed toystar runs as ``toystar mkini`` with the
same options (``python mk_ini.py --help`` lists them).
"""

import sys

from toystar.tools.mkini import main, plot_projections  # noqa: F401  (the script's names)

if __name__ == "__main__":
    sys.exit(main())
