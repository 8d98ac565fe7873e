"""Compiled copies of a template function with some of its globals bound: how the
pair loops are specialised to their terms and to the kernel (numba needs both as
compile-time constants).

``specialise(template, name, **bound)`` copies the template's code with a globals
dict in which each bound name is the given object (a compiled function, a constant)
and compiles the copy with cache=True. numba caches a function under its source file
and qualified name; each copy gets its own name, which carries a digest of the physics
sources (this folder and its subfolders: the terms, the kernels), so that a copy whose
bound functions changed is never served from a stale cache: a second process loads it
from the cache (tests/test_kernels.py checks that it does, without a compile).
"""

import hashlib
import types
from pathlib import Path

from numba import njit


def _physics_digest():
    folder = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*.py")):
        digest.update(path.relative_to(folder).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


DIGEST = _physics_digest()


def specialise(template, name, fastmath=False, parallel=False, inline="never", **bound):
    """A compiled copy of `template` whose globals `bound` are the given objects."""
    code = template.__code__
    copy = types.FunctionType(code, {**template.__globals__, **bound}, name, template.__defaults__)
    copy.__qualname__ = f"{name}_{DIGEST}"
    copy.__doc__ = template.__doc__
    return njit(fastmath=fastmath, cache=True, parallel=parallel, inline=inline)(copy)
