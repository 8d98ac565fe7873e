"""Newtonian self-gravity of the particles, softened by the SPH kernel."""

from math import sqrt
from time import perf_counter

import numpy as np

from toystar.effects.base import Effect, constant_for_star
from toystar.schema import Param, non_negative, one_of, positive


def opening_angle(v):
    # theta = 0 opens every cell (the direct sum, slower); beyond 1 a cell's moments
    # are accepted while the target is nearly inside it
    return None if 0.0 < v <= 1.0 else f"must be in (0, 1], got {v}"


class SelfGravity(Effect):
    """Newtonian self-gravity, each particle's mass spread as the cubic-spline kernel of
    support radius eps (toystar/physics/gravity.py has the force law):

        a_i = -G sum_j m_j g(r_ij, max(eps_i, eps_j)) (x_i - x_j),  g = 1/r^3 beyond eps

    ``method = "tree"`` sums it with a Barnes-Hut octree (toystar/physics/gravity_tree.py:
    O(N log N), grouped walk with quadrupole moments, force error about 0.1 % rms at
    theta = 0.5), ``"direct"`` with the O(N^2)
    sum, the reference the tree is tested against. The potential energy
    (1/2) sum_i m_i phi_i enters the energy budget as "potential".

    ``softening = "auto"`` takes each particle's SPH support radius H_i (the pressure
    effect's h), so gravity and pressure are smoothed alike.
    """

    name = "self_gravity"
    summary = "Newtonian self-gravity softened by the SPH kernel (Barnes-Hut tree, or the direct sum)"
    equation = "a_i = -G sum_j m_j g(r_ij, eps) (x_i - x_j), g = 1/r^3 beyond the softening eps"
    params = {
        "G": Param(("float", "auto"), 1.0, 'gravitational constant G, or "auto": the G that holds '
                   "the [star] polytrope (M, R, K, n) in equilibrium (pi K/(2 R^2) for n = 1)", positive),
        "softening": Param(("float", "auto"), "auto", "support radius eps of the cubic-spline kernel "
                           "each particle's mass is spread over (0: point masses), or \"auto\": the "
                           "SPH kernel's H_i of [effects.pressure]", non_negative),
        "method": Param("str", "tree", "'tree' (Barnes-Hut octree, O(N log N)) or 'direct' "
                        "(the O(N^2) sum, the reference)", one_of("tree", "direct")),
        "theta": Param("float", 0.5, "opening angle of the tree, 0 < theta <= 1: the force error "
                       "falls as about theta^3 (0.1 % rms at 0.5, 0.3 % at 0.7), the cost rises", opening_angle),
    }

    def __init__(self, values, star):
        super().__init__(values, star)
        G = values["G"]
        if G == "auto":
            from toystar.physics.polytrope import self_gravity_constant

            G = constant_for_star(self.name, "G", self_gravity_constant, star, " (a surface needs 0 < n < 5)")
        self.G = G
        self.softening = values["softening"]
        self.method = values["method"]
        self.theta = values["theta"]
        self.what = f"self-gravity ({'tree' if self.method == 'tree' else 'direct sum'})"
        self.seconds = 0.0
        self._eps = None

    @staticmethod
    def needs(values):
        return ({"smoothing_length": 'softening = "auto" (the SPH support radius H)'} if values["softening"] == "auto"
                else {})

    def _softening(self, state):
        if self.softening == "auto":
            return state.h
        if self._eps is None or self._eps.shape[0] != state.n:
            self._eps = np.full(state.n, self.softening)
        return self._eps

    def _parallel(self, n):
        from toystar.parallel import PARALLEL_SUMS_MIN_PARTICLES

        return n >= PARALLEL_SUMS_MIN_PARTICLES

    def accelerate(self, state, a):
        t0 = perf_counter()
        x, m, eps = state.x, state.m, self._softening(state)
        if not np.all(np.isfinite(x)):
            # no tree can be built on them: leave a NaN for the watchdog, which reports the
            # step and keeps the last good state
            a[:] = np.nan
            return
        if self.method == "direct":
            from toystar.physics.gravity import acceleration_direct

            acceleration_direct(x, m, eps, self.G, a)
        else:
            from toystar.physics.gravity_tree import tree_gravity

            a += tree_gravity(x, m, eps, self.G, self.theta, self._parallel(state.n))[0]
        self.seconds += perf_counter() - t0

    def potential(self, state):
        """phi_i at each particle (N,), by the same method as the force."""
        x, m, eps = state.x, state.m, self._softening(state)
        if self.method == "direct":
            from toystar.physics.gravity import potential_direct

            return potential_direct(x, m, eps, self.G)
        from toystar.physics.gravity_tree import tree_gravity

        return tree_gravity(x, m, eps, self.G, self.theta, self._parallel(state.n), potential=True, forces=False)[1]

    def energies(self, state):
        if not np.all(np.isfinite(state.x)):
            return {"potential": float("nan")}
        # summed in particle order: the same figure on any number of threads
        return {"potential": 0.5 * float(np.sum(state.m * self.potential(state)))}

    def attributes(self):
        return {"G": self.G}

    @staticmethod
    def equilibrium(star, attributes):
        from toystar.effects.base import NO_KNOWN_EQUILIBRIUM
        from toystar.physics.polytrope import LaneEmdenProfile

        G = attributes.get("G")
        if G is None:
            return None
        try:
            return LaneEmdenProfile(star, G)
        except (ValueError, ArithmeticError):  # an n without a surface
            return NO_KNOWN_EQUILIBRIUM

    def summary_entries(self, state):
        return {"G": self.G, "self_gravity_method": self.method, "theta": self.theta,
                "softening": self.softening}

    def time_split(self):
        return {self.what: self.seconds}

    def time_scales(self, state):
        scales = {}
        rho = state.fields.get("density")
        if rho is not None and rho.size and np.max(rho) > 0:
            scales["free fall 1/sqrt(G rho_max)"] = 1.0 / sqrt(self.G * float(np.max(rho)))
        return scales
