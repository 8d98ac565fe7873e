"""The neighbour search and the passes over it: cells, the Verlet list, adaptive smoothing
lengths and the pair passes composed from the effects' pair terms."""
