"""Time integrators, chosen by name. They only kick and drift: the accelerations come
from the scene's effects (``System.accelerate``) and the drag's exact kick from
damping's law (``System.kick_weights``).

The names are here, and the schemes are imported on first use, so that a scene can be
read and checked without importing numba.
"""

INTEGRATORS = ("leapfrog", "euler", "yoshida4")


def integrator(name):
    """The scheme of that name: f(state, system, dt, saved=None) -> first bad particle or -1."""
    from toystar.integrators import schemes

    return {"leapfrog": schemes.leapfrog, "euler": schemes.euler, "yoshida4": schemes.yoshida4}[name]
