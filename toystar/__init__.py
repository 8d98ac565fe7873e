"""toystar: a fast smoothed-particle hydrodynamics simulator of a polytropic toy star."""

import os

# numba's OpenMP threads wait for the next parallel loop by spinning for a while, then
# sleeping. The production run has ~10 parallel loops a step, a fraction of a ms
# apart. Measured on the 2-core development machine (a VM): waking a sleeping thread
# costs ~70 us a loop, more than a loop at N = 1000 takes; spinning for up to ~0.5 ms
# (GOMP_SPINCOUNT = 20000) bridges the gaps: the production run took 0.70-0.77 s so, as
# with libgomp's own default (300000, ~10 ms), and 0.9-1.0 s with OMP_WAIT_POLICY=PASSIVE.
# With more busy threads than cores spinning costs: two production runs at once on
# the 2 cores took 3.3-4.0 s each, 1.1-1.3 s with PASSIVE. For many runs at once set
# OMP_WAIT_POLICY=PASSIVE or NUMBA_NUM_THREADS=1 (results do not depend on either).
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "20000"

__version__ = "0.1.0"
