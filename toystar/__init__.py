"""toystar: a fast smoothed-particle hydrodynamics simulator of a polytropic toy star.

In a notebook::

    import toystar
    result = toystar.run("params.toml")          # or a built-in scene's name, a dict, a Scene
    snap = toystar.load(result.paths["final"])   # positions centred on the star
    toystar.view(result.outdir)                  # the run in 3D in a browser
"""

import os

# numba's OpenMP threads wait for the next parallel loop by spinning for a while, then
# sleeping. The production run has ~10 parallel loops a step, a fraction of a ms apart,
# and waking a sleeping thread costs more than such a loop at N = 1000: a short spin
# (GOMP_SPINCOUNT = 20000) bridges the gaps. With more busy threads than cores a thread
# waits for a core instead, so the time loop drops to one thread while other processes
# keep the cores busy (simulation/runtime.py, ThreadsByLoad; results do not depend on
# the count). docs/performance.md has the measurements.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "20000"


# numba reads NUMBA_CACHE_DIR once, when it starts: the folder for its cache (private to
# the user: toystar/caches.py) is chosen first, and a cut cache file made a cache miss
from toystar import caches  # noqa: E402

caches.choose_numba_cache(os.path.dirname(os.path.abspath(__file__)))
caches.guard_numba_cache()

from toystar.version import __version__  # noqa: E402

__all__ = ["__version__", "load", "run", "view"]


def __getattr__(name):
    """toystar.run, toystar.load and toystar.view (toystar/api.py), imported on first
    use, so that ``import toystar`` stays light."""
    if name in ("run", "load", "view"):
        from toystar import environment

        environment.check()  # (before numba starts: api imports it)
        from toystar import api

        return getattr(api, name)
    raise AttributeError(f"module 'toystar' has no attribute {name!r}")
