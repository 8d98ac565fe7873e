"""toystar's version (one place: the package, the snapshots and the summary read it)."""

__version__ = "0.1.0"
