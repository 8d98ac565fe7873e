"""The compile machinery: how toystar turns small compiled functions into fast loops.
Nothing here is physics; the physics (toystar/physics/, toystar/schemes/) is written
as plain numba functions and declarations, and this package makes the loops of them.

* ``specialise.py``: compiled copies of a template with some globals bound (a
  compiled function, a constant), cached on disk under a name carrying the digest
  of the physics sources; ``id_chain`` builds the ``if kernel == id`` chains with it
  (the kernels, the adaptive-h row sums), which fold to one kernel where the id is a
  compile-time constant.
* ``chunked.py``: the one parallel dispatch of a loop over the particles, a prange
  over chunks each written by one thread (results independent of the thread count).
* ``pair_term.py``: what a pair term declares (sums, arrays, constants, finish), and
  the check of a declaration against the term's source.
* ``pair_passes.py``: the passes over the neighbour list, generated as source from
  the declarations of a pass's terms, written to a cache folder and compiled.

docs/developer/compile-machinery.md describes the whole. This package imports no
numba at its top, so a scene can be read without it.
"""

# fastmath flags of the compiled SPH loops: reassociation lets LLVM add a particle's
# terms in SIMD lanes (results change at round-off), contraction fuses multiply-adds.
# Never 'nnan', 'ninf' or 'fast': they would let the compiler assume NaN/Inf away, and
# the watchdog must see them. Code compiled with them writes integer powers as
# products, never x ** n: numba compiles x ** n into a helper shared by every function
# of the process, under the flags of the first that needed it, so the machine code of
# a loop (and its round-off) would depend on what the process, and so the cache,
# compiled before it (issue 34 (10); tests/test_hostile_caches.py checks both).
SIMD_FASTMATH = {"reassoc", "contract", "nsz"}
