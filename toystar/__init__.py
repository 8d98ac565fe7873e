"""toystar: a fast smoothed-particle hydrodynamics simulator of a polytropic toy star.

In a notebook::

    import toystar
    result = toystar.run("params.toml")          # or a built-in scene's name, a dict, a Scene
    snap = toystar.load(result.paths["final"])   # positions centred on the star
"""

import os

# numba's OpenMP threads wait for the next parallel loop by spinning for a while, then
# sleeping. The production run has ~10 parallel loops a step, a fraction of a ms apart,
# and waking a sleeping thread costs more than such a loop at N = 1000: a short spin
# (GOMP_SPINCOUNT = 20000) bridges the gaps. With more busy threads than cores spinning
# costs instead: for many runs at once set OMP_WAIT_POLICY=PASSIVE or
# NUMBA_NUM_THREADS=1 (results do not depend on either). README, "Performance", has
# the measurements.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "20000"

from toystar.version import __version__  # noqa: E402

__all__ = ["__version__", "load", "run"]


def __getattr__(name):
    """toystar.run and toystar.load (toystar/api.py), imported on first use, so that
    ``import toystar`` stays light."""
    if name in ("run", "load"):
        from toystar import api

        return getattr(api, name)
    raise AttributeError(f"module 'toystar' has no attribute {name!r}")
