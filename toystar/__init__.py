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



def _writable(folder):
    """Whether files can be created in `folder` (made if missing): tried, not asked
    (os.access says yes to root on a read-only mount)."""
    import tempfile

    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".toystar-probe")
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def _numba_cache():
    """A writable place for numba's cache of the compiled kernels: without one, numba's
    cache=True is a RuntimeError at import (a read-only install whose home is read-only
    too). The package's own __pycache__ (numba's default), else NUMBA_CACHE_DIR if it is
    writable, else the user's cache folder, else the temporary folder; with none of them
    caching is turned off, with one line of warning (every run then compiles)."""
    import sys
    import tempfile

    here = os.path.dirname(os.path.abspath(__file__))
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and _writable(given):
        return
    if not given and _writable(os.path.join(here, "__pycache__")):
        return
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for folder in (os.path.join(home, "toystar", "numba"),
                   os.path.join(tempfile.gettempdir(), f"toystar-numba-{os.getuid() if hasattr(os, 'getuid') else 0}")):
        if _writable(folder):
            os.environ["NUMBA_CACHE_DIR"] = folder
            return
    from numba.core.dispatcher import Dispatcher

    Dispatcher.enable_caching = lambda self: None
    print("toystar: warning: no writable folder for numba's cache of compiled code (the package, "
          "NUMBA_CACHE_DIR, ~/.cache, the temporary folder): caching off, every run compiles its kernels",
          file=sys.stderr)


_numba_cache()

from toystar.version import __version__  # noqa: E402

__all__ = ["__version__", "load", "run", "view"]


def __getattr__(name):
    """toystar.run, toystar.load and toystar.view (toystar/api.py), imported on first
    use, so that ``import toystar`` stays light."""
    if name in ("run", "load", "view"):
        from toystar import api

        return getattr(api, name)
    raise AttributeError(f"module 'toystar' has no attribute {name!r}")
