"""Linear gravity a = -lambda x toward the origin."""

from math import sqrt

import numpy as np

from toystar.effects.base import Effect, constant_for_star
from toystar.physics.polytrope import linear_gravity_constant
from toystar.schema import Param, positive


class LinearGravity(Effect):
    """Linear gravity a = -lambda x toward the origin.

    lambda = "auto" takes the value that holds the [star] polytrope in equilibrium:
    lambda = 2K(1+n) pi^(-3/(2n)) [M Gamma(5/2+n)/(R^3 Gamma(1+n))]^(1/n) / R^2.
    Potential energy sum_i m_i lambda r_i^2 / 2; period 2 pi / sqrt(lambda).
    """

    name = "linear_gravity"
    summary = "linear gravity a = -lambda x (lambda from the polytrope formula by default)"
    equation = "a = -lambda x"
    params = {"lambda": Param(("float", "auto"), "auto",
                              'lambda, or "auto" for the polytrope formula of [star]', positive)}

    def __init__(self, values, star):
        super().__init__(values, star)
        lam = values["lambda"]
        self.lam = constant_for_star(self.name, "lambda", linear_gravity_constant, star) if lam == "auto" else lam
        from toystar.physics.external import add_linear_force  # compiled: only when a scene has gravity

        self._add_linear_force = add_linear_force

    def accelerate(self, state, a):
        """a += -lambda x."""
        self._add_linear_force(a, state.x, self.lam)

    def attributes(self):
        return {"lambda": self.lam}

    @staticmethod
    def equilibrium(star, attributes):
        from toystar.physics.polytrope import ToyStarProfile

        lam = attributes.get("lambda")
        return None if lam is None else ToyStarProfile(star, lam)

    def energies(self, state):
        x = state.x
        # the plain sum over particles in order: the same figure on any number of threads
        return {"potential": 0.5 * self.lam * float(np.sum(state.m * np.einsum("ij,ij->i", x, x)))}

    def time_scales(self, state):
        return {"gravity 1/sqrt(lambda)": 1.0 / sqrt(self.lam)}

    def stability_limits(self, integrator, system):
        # the integrator's own bound on x'' = -lambda x - nu v (leapfrog: 2/sqrt(lambda)
        # without drag), from its one-step map
        from toystar.integrators.stability import oscillator_limit

        limit = oscillator_limit(integrator, sqrt(self.lam), system)
        return {f"gravity ({integrator} on x'' = -lambda x - nu v)": limit}
