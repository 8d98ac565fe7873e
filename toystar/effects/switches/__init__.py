"""The viscosity's switches (``[effects.viscosity] switch``): one file each in this
folder, each defining ``SWITCH``, a subclass of ``base.Switch``; the folder is the
registry, so a new switch is its file here and its pair terms in toystar/physics/
(two files: docs/developer/schemes.md). Reading a scene imports no numba: a
switch imports its terms when the run asks for them.
"""

import importlib
import pkgutil

from toystar.effects.switches.base import Switch


def _registry():
    found = {}
    for module in sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name != "base"):
        cls = importlib.import_module(f"{__name__}.{module}").SWITCH
        found[cls.name] = cls
    # "none" first: the default, and the first choice the parameter's help names
    return {"none": found.pop("none"), **found}


REGISTRY = _registry()

__all__ = ["REGISTRY", "Switch"]
