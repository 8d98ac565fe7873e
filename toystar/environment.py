"""The environment variables that change what toystar does, checked as its options
are: a value that cannot be used is refused in one line naming the variable
(ConfigError, exit code 2), before a command writes anything or numba starts (numba's
own import is a traceback for NUMBA_NUM_THREADS=0). The command line checks them
before each command (toystar/cli.py), the API before a run (toystar/api.py).

An empty value is an unset one, but for NUMBA_NUM_THREADS (numba warns on it)."""

import importlib.util
import os
import re

import toystar.caches as caches
from toystar.errors import ConfigError

# numba's names (numba/np/ufunc/parallel.py); it raises ValueError at the first parallel loop on any other
THREADING_LAYERS = ("default", "safe", "forksafe", "threadsafe", "tbb", "omp", "workqueue")


def _threads(value):
    try:
        if int(value.strip()) >= 1:
            return None
    except ValueError:
        pass
    return "must be a whole number of threads, at least 1"


def _layer(value):
    layer = value.strip().lower()  # (numba lowers it)
    if layer not in THREADING_LAYERS:
        return f"must be one of {', '.join(THREADING_LAYERS)} (numba's threading layers)"
    # numba's tbb layer loads Intel's TBB from the tbb package, and raises at the first
    # parallel loop without it; looked up, not imported, so numba is not started here
    if layer == "tbb" and importlib.util.find_spec("tbb") is None:
        return "names numba's tbb layer, which needs the tbb package (pip install tbb): not installed"
    return None


def _wait_policy(value):
    return None if value.strip().lower() in ("active", "passive") else "must be ACTIVE or PASSIVE"


def _spin_count(value):
    # libgomp's forms: a count with an optional k/M/G/T, or infinite
    if re.fullmatch(r"\s*(infinite|infinity|\d+\s*[kKmMgGtT]?)\s*", value):
        return None
    return "must be a whole number of spins (a k, M, G or T after it allowed) or infinite"


def _cache_folder(value):
    why = caches.check_given(value)
    if why is None:
        return None
    return (f"{why}: a folder toystar loads compiled code from must be yours and writable by you alone "
            f"(chmod go-w, or name another)")


RULES = {
    "NUMBA_NUM_THREADS": _threads,
    "NUMBA_THREADING_LAYER": _layer,
    "NUMBA_CACHE_DIR": _cache_folder,
    "TOYSTAR_CACHE_DIR": _cache_folder,
    "OMP_WAIT_POLICY": _wait_policy,
    "GOMP_SPINCOUNT": _spin_count,
}


def given(name):
    """The variable's value as the user set it (toystar may have set NUMBA_CACHE_DIR
    since: toystar/caches.py), None if unset or empty (but NUMBA_NUM_THREADS)."""
    value = caches.GIVEN_NUMBA_CACHE_DIR if name == "NUMBA_CACHE_DIR" else os.environ.get(name)
    if value == "" and name != "NUMBA_NUM_THREADS":
        return None
    return value


def check():
    """ConfigError, in one line naming the first variable that cannot be used."""
    for name, rule in RULES.items():
        value = given(name)
        problem = None if value is None else rule(value)
        if problem:
            raise ConfigError(f"environment variable {name}={value!r}: {problem}")
