"""The scene's effects (and its SPH scheme) as the integrators see them: one
acceleration, one drag."""

from toystar.effects.damping import kick_weights
from toystar.schemes.base import Scheme


class System:
    """The effects of a scene. ``accelerate(state)`` sets state.a to the sum of the
    effects' accelerations at state.x (the drag excluded); ``kick_weights(t)`` are the
    (decay, weight) of an exact kick over t under the summed drag (damping's law)."""

    def __init__(self, effects):
        self.effects = effects
        # the run's SPH scheme among them (toystar/schemes/), or None
        self.scheme = next((e for e in effects if isinstance(e, Scheme)), None)
        self.drag_rate = sum(e.drag_rate for e in effects)
        self.field_effects = [e for e in effects if e.accelerate is not None]
        self.stepped_effects = [e for e in effects if e.after_step is not None]
        self.force_passes = 0  # acceleration evaluations

    def prepare(self, state):
        for effect in self.effects:
            effect.prepare(state)

    def accelerate(self, state):
        """state.a <- the sum of the effects' accelerations at state.x."""
        self.force_passes += 1
        state.a.fill(0.0)
        for effect in self.field_effects:
            effect.accelerate(state, state.a)

    def after_step(self, state, dt):
        """After a step of dt (0: the state a run starts or resumes from)."""
        for effect in self.stepped_effects:
            effect.after_step(state, dt)

    def losses(self):
        out = {}
        for effect in self.effects:
            out.update(effect.losses())
        return out

    def kick_weights(self, t):
        return kick_weights(t, self.drag_rate)

    def attributes(self):
        out = {}
        for effect in self.effects:
            out.update(effect.attributes())
        return out

    def time_split(self):
        """{what: wall seconds} the effects have spent in their passes so far."""
        out = {}
        for effect in self.effects:
            out.update(effect.time_split())
        return out

    def find(self, name):
        return next((e for e in self.effects if e.name == name), None)
