"""The SPH pressure force of a polytropic gas: the sheet's eq. (2), as the pressure
term of the run's scheme."""

from math import sqrt

import numpy as np

from toystar.effects.base import Effect
from toystar.schemes import scheme_class, scheme_params


class Pressure(Effect):
    """SPH pressure force of a polytropic gas.

    rho_i = sum_j m_j W(r_ij, H_i)                                        (sheet eq. 1)
    p_i = K rho_i^gamma,  gamma = 1 + 1/n,  c_i = sqrt(gamma p_i / rho_i)
    dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W(r_ij, H_ij)   (sheet eq. 2)

    K and n come from [star]. This effect is the pressure term and nothing else: it
    contributes eq. (2)'s pair term (toystar/physics/sph.py, ``PRESSURE_FORCE``) to the
    force stage of the run's SPH scheme (toystar/schemes/), which runs it in its own
    form, and books the internal energy its work stores. The scheme, whose settings
    are this table's (h, eta, kernel, neighbours, skin, scheme), owns the density sum
    (eq. 1), the EOS, the smoothing lengths, the neighbour list and the passes.

    With ``h = "adaptive"`` (the grad-h scheme) each H_i follows the density,
    H_i = eta (m_i/rho_i)^(1/3) (about 4 pi/3 eta^3 neighbours), solved together with
    rho_i every step, and the force carries the grad-h terms (Springel & Hernquist 2002):
    dv_i/dt = -sum_j m_j [p_i/(Omega_i rho_i^2) grad W(H_i) + p_j/(Omega_j rho_j^2) grad W(H_j)].
    """

    name = "pressure"
    summary = "SPH density (eq. 1), polytropic EOS and pressure force (eq. 2)"
    equation = "dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij, p = K rho^(1+1/n)"
    params = scheme_params()
    # this table's values build the run's scheme (effects/__init__.py build_effects)
    configures_scheme = True

    def __init__(self, values, star):
        super().__init__(values, star)
        self.K = star["K"]
        self.gamma = 1.0 + 1.0 / star["n"]

    def pair_terms(self):
        from toystar.physics.sph import PRESSURE_FORCE

        return {"force": (PRESSURE_FORCE,)}

    def internal_energy(self, state):
        """u = K rho^(gamma - 1) / (gamma - 1) per unit mass, of the scheme's density."""
        from toystar.physics.eos import internal_energy

        return internal_energy(state.fields["density"], self.K, self.gamma)

    def energies(self, state):
        return {"internal": float(np.sum(state.m * self.internal_energy(state)))}

    @staticmethod
    def provides(values):
        return scheme_class(values).provides(values)

    def snapshot_fields(self, state):
        return {"internal_energy": self.internal_energy(state)} if "density" in state.fields else {}

    def time_scales(self, state):
        speed = state.fields["sound_speed"] + np.sqrt(np.sum(state.v ** 2, axis=1))
        amax = float(np.sqrt(np.max(np.sum(state.a ** 2, axis=1)))) if state.n else 0.0
        h = float(np.min(state.h))  # the smallest support: the shortest crossing
        scales = {"sound crossing h/(c+|v|)": float(h / np.max(speed))}
        if amax > 0.0:
            scales["acceleration sqrt(h/|a|)"] = sqrt(h / amax)
        return scales
