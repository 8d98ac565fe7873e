"""Effects: the forces a scene can name, one file each. Only the effects a scene names
are built and run, so a scene without ``pressure`` does no density sum and no
neighbour search.

To add an effect, write its class (a subclass of ``base.Effect``, with its force law
in ``accelerate`` or ``drag_rate``) in a file of its own and add it to ``REGISTRY``;
the integrators and the driver never name effects.
"""

from toystar.effects.damping import Damping
from toystar.effects.linear_gravity import LinearGravity
from toystar.effects.pressure import Pressure
from toystar.effects.self_gravity import SelfGravity
from toystar.effects.viscosity import Viscosity

REGISTRY = {cls.name: cls for cls in (Pressure, LinearGravity, SelfGravity, Damping, Viscosity)}


def equilibrium_profile(star, attributes):
    """The analytic equilibrium of a run whose effects report `attributes`: the one that
    the one effect which knows its equilibrium gives (Effect.equilibrium), or None
    where the run has no single known one (no such effect, two, or one that knows none)."""
    from toystar.effects.base import NO_KNOWN_EQUILIBRIUM

    given = [p for cls in REGISTRY.values() if (p := cls.equilibrium(star, attributes)) is not None]
    return given[0] if len(given) == 1 and given[0] is not NO_KNOWN_EQUILIBRIUM else None


def build_effects(effects_config, star):
    """The run's parts: the effects a scene names, in a fixed order (the registry's),
    and, where an effect's table configures one (Effect.configures_scheme:
    [effects.pressure]), the SPH scheme (toystar/schemes/) just before that effect, with
    the pair terms of all of them joined to it (Scheme.join). The scheme keeps an
    effect's hooks (schemes/base.py)."""
    effects = [REGISTRY[name](values, star) for name, values in effects_config.items()]
    owner = next((k for k, e in enumerate(effects) if e.configures_scheme), None)
    if owner is None:
        return effects
    from toystar.schemes import build_scheme

    scheme = build_scheme(effects[owner].values, star, effects)
    return effects[:owner] + [scheme] + effects[owner:]
