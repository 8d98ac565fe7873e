"""The passes over the neighbour list, composed from the pair terms that a scene's
effects register (their declarations: toystar/compile/pair_term.py).

A pass runs its terms over every particle's row of the Verlet list, as SWIFT's
neighbour loops call its ``runner_iact_*`` functions: it reads the row, computes
dx = x_i - x_j and r for each entry, adds each term's contributions to the sums it
declares, stores the sums in the particles' fields and runs the terms' ``finish``. The
terms of one stage (the density stage, the force stage) share one pass, whichever
effects they come from: an artificial viscosity adds no pass of its own. Each
particle's terms are added in the fixed order of its row and each chunk of particles
is written by one thread, so the result does not depend on the number of threads. The
row loops are compiled with SIMD_FASTMATH: LLVM adds a row's terms in SIMD lanes.

How a pass is made: its source is generated from the declarations (the signature from
the particles' container fields, one accumulator per declared sum component, the
kernel's id a literal, so that each term's kernel branch is compiled away) and written
into a cache folder (``$TOYSTAR_CACHE_DIR``, else ``$XDG_CACHE_HOME/toystar`` or
``~/.cache/toystar``, each used only while private to the user: toystar/caches.py)
under a name that is the digest of the source, as PySPH writes its generated code; the
source carries the digest of the physics sources. The module is then run from that
text (no bytecode is read or written) and compiled with cache=True: numba's on-disk
cache works on it as on any module, so a second process imports the same file and loads the loops from the
cache (tests/test_compile_cache.py). Generated source, not a copy of a fixed template,
because the number of arguments and of sums varies with the terms: a fixed template
could only take the container whole (numba checks a named tuple's types more slowly
than plain array arguments) or a fixed number of slots.

The parallel loop calls the row loop, and the row loop is loaded before it, in every
process: numba's cached parallel loop carries a copy of the row loop of its own,
optimised otherwise (the sums come out in another order), which the process would run
when the row loop is not loaded yet; in the process that compiled them, the row loop
always was. Loading it first makes a cold-cache run and a resumed one agree bit for
bit (tests/test_resume.py).
"""

import hashlib
import logging
import os
import sys
import types
from collections import namedtuple
from pathlib import Path

import numpy as np

from toystar.caches import cache_places, check_given, first_private
from toystar.compile import SIMD_FASTMATH
from toystar.compile.chunked import chunked
from toystar.compile.pair_term import check_declaration
from toystar.compile.specialise import DIGEST
from toystar.errors import ToystarError
from toystar.parallel import PARALLEL_SUMS_MIN_PARTICLES

# the neighbour list's arrays in its cell order, which every container starts with
LIST_FIELDS = ("x", "y", "z", "m", "inv_h")
_CHUNK = 512  # particles a parallel task sums


def container_fields(terms):
    """(array fields, constant fields) of the container that `terms` read: the list's
    arrays first, then each name in the order the terms first declare it."""
    arrays, constants = list(LIST_FIELDS), []
    for term in terms:
        arrays += [f for f in term.arrays if f not in arrays]
        constants += [c for c in term.constants if c not in constants]
    return tuple(arrays), tuple(constants)


_CONTAINERS = {}


def empty_particles(terms, n, constants):
    """A container (a named tuple) of N particles with every array field the terms
    declare allocated (float64), and the constants' values from `constants` {name:
    value} (the kernel's id an int64, the others float)."""
    arrays, names = container_fields(terms)
    fields = arrays + names
    if fields not in _CONTAINERS:
        _CONTAINERS[fields] = namedtuple("Particles", fields)
    values = [np.int64(constants[c]) if c == "kernel" else float(constants[c]) for c in names]
    return _CONTAINERS[fields](*(np.empty(n) for _ in arrays), *values)


def _cache_folder():
    """Where the generated passes go (private to the user: toystar/caches.py): the
    first of $TOYSTAR_CACHE_DIR, the user's cache ($XDG_CACHE_HOME or ~/.cache), the
    temporary folder (a read-only home still runs) that is private and writable, else a
    fresh private folder for this process; a TOYSTAR_CACHE_DIR others could write to is
    refused. Chosen once a process for each set of those places."""
    given = os.environ.get("TOYSTAR_CACHE_DIR") or None
    places = cache_places(given, "pair_passes")
    key = tuple((above, names) for above, names in places)
    if key not in _FOLDERS:
        why = given and check_given(given)
        if why:
            raise ToystarError(f"environment variable TOYSTAR_CACHE_DIR={given!r}: {why}: toystar runs "
                               f"the code it generates from there; give a folder only you can write to")
        folder, why = first_private(places, "toystar-pair-passes-", inside="__pycache__")
        if folder is None:
            raise ToystarError(f"no private writable folder for toystar's generated pair passes ({why}): set "
                               f"TOYSTAR_CACHE_DIR to one")
        if why:
            logging.getLogger("toystar").warning(
                "warning: no private folder for toystar's generated pair passes (%s): a fresh one for this run, "
                "which compiles them", why)
        _FOLDERS[key] = Path(folder)
    return _FOLDERS[key]


_FOLDERS = {}


def _import_from(func):
    f = getattr(func, "py_func", func)
    return f.__module__, f.__name__


def _source(terms, fields, kernel):
    """The module text of one pass: rows(first, last, *fields, start, end, index) (its
    parallel chunks: toystar/compile/chunked.py)."""
    args = ", ".join(fields)
    ctor = ", ".join(str(int(kernel)) if f == "kernel" else f for f in fields)
    lines = [f"# toystar pair pass, generated (toystar/compile/pair_passes.py); physics {DIGEST}",
             "from collections import namedtuple", "from math import sqrt", "",
             "from numba import njit", ""]
    for k, term in enumerate(terms):
        lines.append("from {} import {} as T{}".format(*_import_from(term.function), k))
        if term.finish is not None:
            lines.append("from {} import {} as F{}".format(*_import_from(term.finish), k))
    components = []  # every sum component of the pass, in order of first declaration
    for term in terms:
        components += [c for c in term.components() if c not in components]
    acc = {c: f"s{n}" for n, c in enumerate(components)}

    def call(k, term, pair):
        outs = [f"c{k}_{n}" for n in range(len(term.components()))]
        return outs, f"{', '.join(outs)} = T{k}({pair}, P)"

    lines += ["", f"Particles = namedtuple('Particles', {' '.join(fields)!r})", "", "",
              "@njit(fastmath={" + ", ".join(repr(f) for f in sorted(SIMD_FASTMATH)) + "}, cache=True)",
              f"def rows(first, last, {args}, start, end, index):",
              f"    P = Particles({ctor})",
              "    for i in range(first, last):"]
    self_parts = {c: [] for c in components}
    for k, term in enumerate(terms):
        if term.self_pair:
            outs, text = call(k, term, "i, i, 0.0, 0.0, 0.0, 0.0")
            lines.append("        " + text)
            for c, o in zip(term.components(), outs):
                self_parts[c].append(o)
    for c in components:
        lines.append(f"        {acc[c]} = {' + '.join(self_parts[c]) if self_parts[c] else '0.0'}")
    lines += ["        for t in range(start[i], end[i]):",
              "            j = index[t]",
              "            dx = P.x[i] - P.x[j]",
              "            dy = P.y[i] - P.y[j]",
              "            dz = P.z[i] - P.z[j]",
              "            r = sqrt(dx * dx + dy * dy + dz * dz)"]
    parts = {c: [] for c in components}
    for k, term in enumerate(terms):
        outs, text = call(k, term, "i, j, dx, dy, dz, r")
        lines.append("            " + text)
        for c, o in zip(term.components(), outs):
            parts[c].append(o)
    lines += [f"            {acc[c]} += {' + '.join(parts[c])}" for c in components]
    lines += [f"        P.{c}[i] = {acc[c]}" for c in components]
    lines += [f"        F{k}(i, P)" for k, term in enumerate(terms) if term.finish is not None]
    lines.append("")
    return "\n".join(lines)


def module_name(source):
    """The module name of a generated source: the digest of its text."""
    return "toystar_pair_pass_" + hashlib.sha256(source.encode()).hexdigest()[:20]


def _load(source, check=None):
    """The module of a generated source: written once into the cache folder (under the
    digest of its text: never rewritten, so numba's cache of it stays valid), run from
    the source in hand (never from bytecode or text in the folder), once per process.
    `check()` runs before the source is first written."""
    name = module_name(source)
    if name in sys.modules:
        return sys.modules[name]
    folder = _cache_folder()
    path = folder / f"{name}.py"
    if not path.is_file() or path.read_text() != source:
        if check is not None:
            check()
        partial = folder / f".{name}.{os.getpid()}.tmp"
        try:
            partial.write_text(source)
            os.replace(partial, path)  # whole or not at all: another process may import it now
        except OSError as exc:
            partial.unlink(missing_ok=True)  # (a full disk: no empty file left behind)
            raise OSError(exc.errno, f"{exc.strerror} (toystar's generated code: free some room there, or set "
                                     f"TOYSTAR_CACHE_DIR to another folder)", str(path)) from exc
    module = types.ModuleType(name)
    module.__file__ = str(path)  # numba's cache of the module's loops is named by its file
    sys.modules[name] = module  # before it runs: numba's cache names its types by module
    exec(compile(source, str(path), "exec"), module.__dict__)  # noqa: S102 - the text generated above
    return module


class PairPass:
    """One pass over the list running `terms` (PairTerm) on a container with `fields`,
    specialised to `kernel`. ``pass_(P, nl)``, P the particles in the list's cell order
    and nl the VerletList, runs it: in parallel chunks from PARALLEL_SUMS_MIN_PARTICLES
    on. ``runs`` counts the calls (the contract test checks that a scene runs only its
    effects' passes)."""

    def __init__(self, terms, fields, kernel):
        self.terms, self.fields, self.kernel = tuple(terms), tuple(fields), int(kernel)
        self.source = _source(self.terms, self.fields, self.kernel)
        module = _load(self.source, self._check)
        self.rows = module.rows
        self._loop = chunked(module.rows, _CHUNK, PARALLEL_SUMS_MIN_PARTICLES)
        self.parallel_rows = self._loop.parallel
        self.runs = 0

    def _check(self):
        """Each term's declaration against its source (compile/pair_term.py)."""
        for term in self.terms:
            check_declaration(term, LIST_FIELDS)

    @property
    def names(self):
        return tuple(term.name for term in self.terms)

    def compiled(self):
        """How many compiled signatures this pass holds, row and parallel loops together."""
        return len(self.rows.signatures) + len(self.parallel_rows.signatures)

    def __call__(self, P, nl):
        # the container's fields one by one: numba checks the types of plain array
        # arguments faster than those of a named tuple, and builds the tuple inside
        self.runs += 1
        loop, n = self._loop, P[0].shape[0]
        # the chunked dispatch's choice made here, without its two Python frames in
        # between (each repacks the 20-odd arguments: 3 us a pass, 2 % of the production run)
        if n < loop.min_particles:
            loop.rows(0, n, *P, nl.start, nl.end, nl.index)
        elif loop.rows_loaded:
            loop.parallel(*P, nl.start, nl.end, nl.index)
        else:
            loop.run(n, *P, nl.start, nl.end, nl.index)


_PASSES = {}


def pair_pass(terms, P):
    """The pass running `terms` on containers like P (made once per process)."""
    key = (tuple(terms), P._fields, int(P.kernel))
    if key not in _PASSES:
        _PASSES[key] = PairPass(terms, P._fields, P.kernel)
    return _PASSES[key]


def passes_made():
    """Every pass this process has composed (the cost of a scene: tests)."""
    return list(_PASSES.values())
