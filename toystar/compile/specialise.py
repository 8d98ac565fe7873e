"""Compiled copies of a template function with some of its globals bound: how the
pair loops are specialised to their terms and to the kernel (numba needs both as
compile-time constants), and the chains of ``if kernel == id`` links built with them.

``specialise(template, name, **bound)`` copies the template's code with a globals
dict in which each bound name is the given object (a compiled function, a constant)
and compiles the copy with cache=True. numba caches a function under its source file
and qualified name; each copy gets its own name, which carries a digest of the physics
sources (toystar/physics/, toystar/schemes/ and this package: the terms, the kernels,
the loops), so that a copy whose bound functions changed is never served from a stale
cache: a second process loads it from the cache (tests/test_kernels.py checks that it
does, without a compile).

``id_chain(select, last, forms, name)`` is the one way a function of a kernel's id is
made: a chain of ``select`` links (``if kernel == ID: return FORM(...)`` else
``OTHERWISE(...)``) ending in ``last``, one link per form, inlined, so that a loop in
which the id is a literal folds it to one form (physics/kernels.py,
neighbours/smoothing.py).
"""

import hashlib
import types
from pathlib import Path

from numba import njit

# the sources the compiled loops are made of, relative to the package
_SOURCES = ("physics", "schemes", "compile")


def _physics_digest():
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for folder in _SOURCES:
        for path in sorted((package / folder).rglob("*.py")):
            digest.update(path.relative_to(package).as_posix().encode())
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


def id_chain(select, last, forms, name, **options):
    """One compiled function of an id (its argument named by the templates) that runs
    forms[id]: `last` with FORM = forms[-1] (ids outside the list are never made), and
    before it a `select` link per form with ID, FORM and OTHERWISE (the rest of the
    chain) bound; link k is named f"{name}{k}". `options` go to every link (inline)."""
    chain = specialise(last, f"{name}{len(forms) - 1}", FORM=forms[-1], **options)
    for k in range(len(forms) - 2, -1, -1):
        chain = specialise(select, f"{name}{k}", ID=k, FORM=forms[k], OTHERWISE=chain, **options)
    return chain
