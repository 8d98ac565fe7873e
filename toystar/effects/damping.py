"""Linear damping a = -nu v."""

from math import exp, expm1

from toystar.effects.base import Effect
from toystar.schema import Param, non_negative


def kick_weights(t, nu):
    """(decay, weight) of the exact kick over a time t under a = a_field - nu v:
    v' = a - nu v at fixed a gives v <- exp(-nu t) v + a (1 - exp(-nu t))/nu, i.e.
    v <- decay v + weight a (v + t a when nu = 0). Stable for any nu t, and a stiff drag
    gives the right overdamped drift v -> a/nu, where the explicit v += -nu v t is
    unstable for nu t > 2."""
    if nu == 0.0:
        return 1.0, t
    return exp(-nu * t), -expm1(-nu * t) / nu


class Damping(Effect):
    """Linear damping a = -nu v, solved exactly inside every kick (:func:`kick_weights`),
    so it is stable for any nu dt. It removes energy at the rate sum_i m_i nu v_i^2."""

    name = "damping"
    summary = "linear damping a = -nu v (integrated exactly: stable for any nu dt)"
    equation = "a = -nu v"
    params = {"nu": Param("float", 0.1, "damping coefficient nu", non_negative)}

    def __init__(self, values, star):
        super().__init__(values, star)
        self.drag_rate = values["nu"]

    def time_scales(self, state):
        return {"damping 1/nu": 1.0 / self.drag_rate} if self.drag_rate > 0 else {}
