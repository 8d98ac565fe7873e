"""toystar: a fast smoothed-particle hydrodynamics simulator of a polytropic toy star."""

__version__ = "0.1.0"
