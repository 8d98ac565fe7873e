"""When a loop runs in parallel. The choice depends on the number of particles
alone, never on the number of threads, and every parallel loop computes each element
by the same expression as its serial twin, so it never changes a result.

Below these sizes a parallel launch costs more than the loop it shares out (the
docs/performance.md has the measurements).
"""

# elementwise passes over the particles (kick, drift, gather, scatter)
PARALLEL_MIN_PARTICLES = 20000
# the pair loops and the neighbour-list build (below this there are too few chunks)
PARALLEL_SUMS_MIN_PARTICLES = 1000
