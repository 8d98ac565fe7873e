"""toystar: a fast smoothed-particle hydrodynamics simulator of a polytropic toy star."""

import os

# numba's OpenMP threading layer spin-waits between parallel loops by default; with
# more busy threads than cores (a laptop doing other work, or parallel test runs) the
# production run measured 69 s instead of 11 s. Waiting passively costs little when
# the machine is idle. Set OMP_WAIT_POLICY yourself to override.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
