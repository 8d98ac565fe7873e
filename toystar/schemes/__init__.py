"""The SPH schemes: the formulations a scene can choose, one module (or folder) each,
registered here by name. A scheme owns the neighbour list, the particle container,
the smoothing-length solve and the ordered passes of a step (schemes/base.py); the
effects contribute pair terms to it.

A scene names its scheme in the table that holds the SPH settings,
``[effects.pressure] scheme = "gradh"`` (the default: schemes/gradh_sph.py) or
``"iad"`` (linearly exact gradients: schemes/iad.py). Reading a scene imports no numba: a scheme module imports its
compiled parts when it is built.
"""

from toystar.schema import Param, one_of
from toystar.schemes.gradh_sph import GradhSPH
from toystar.schemes.iad import IADSPH

REGISTRY = {cls.name: cls for cls in (GradhSPH, IADSPH)}
DEFAULT = GradhSPH.name


def scheme_params():
    """The parameters of the table that configures the scheme: every registered
    scheme's settings, and ``scheme``, which chooses one."""
    params = {k: p for cls in REGISTRY.values() for k, p in cls.params.items()}
    params["scheme"] = Param("str", DEFAULT, "the SPH scheme (toystar/schemes/): " + "; ".join(
        f"'{name}': {cls.summary}" for name, cls in REGISTRY.items()), one_of(*REGISTRY))
    return params


def scheme_class(values):
    """The registered class of the scheme `values` (a table's checked values) name."""
    return REGISTRY[values.get("scheme", DEFAULT)]


def build_scheme(values, star, effects):
    """The scheme `values` choose, with the pair terms of `effects` joined to it."""
    scheme = scheme_class(values)({k: v for k, v in values.items() if k != "scheme"}, star)
    scheme.join(effects)
    return scheme
