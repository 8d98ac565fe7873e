"""The IAD0 scheme: SPH with linearly exact, conservative gradients (the integral
approach to derivatives, Garcia-Senz, Cabezon & Escartin 2012; SPH-EXA's Density -> IAD
-> MomentumEnergyIAD; Rosswog 2015's matrix-inverted gradients).

Its passes, in the order a step runs them, are the grad-h scheme's (schemes/gradh_sph.py)
with one more between the density and the force:

1. the neighbour list; 2. the smoothing lengths (adaptive h: the grad-h scheme's solve,
   H_i = eta (m_i/rho_i)^(1/3), unchanged); 3. the density stage (eq. 1 and the EOS with
   a fixed h, and the effects' density terms);
4. **the matrix stage**: tau_i = sum_j (m_j/rho_j) (x_j - x_i)(x_j - x_i)^T W(r_ij, H_i),
   inverted in place, C_i = tau_i^-1, or the standard gradient kept for the particles
   whose tau_i is ill-conditioned (toystar/physics/iad.py, MATRIX_PASS);
5. the force stage: the pressure effect's eq. (2) in this scheme's form, C_i (x_j - x_i)
   W(r_ij, H_i) in place of grad_i W(r_ij, H_i) (PRESSURE_FORCE_IAD), and the effects'
   force terms (the viscosity, in its own standard form);
6. back from cell order.

The density sum and the smoothing lengths are the standard scheme's; the grad-h factor
Omega is dropped from the force (IAD0's force is not derived from the grad-h
Lagrangian; the rho_i it divides by is the same). Linear momentum is conserved to
round-off (the pair force is antisymmetric); angular momentum and energy are not exactly
(the pair force is not along x_ij): tests/test_iad.py measures them. The all-pairs
reference has no IAD form: the scheme runs on the Verlet list only.
"""

import numpy as np

from toystar.errors import ConfigError
from toystar.schemes.gradh_sph import GradhSPH


class IADSPH(GradhSPH):
    """IAD0 on the grad-h scheme's list, density and smoothing lengths (the module
    docstring)."""

    name = "iad"
    summary = ("IAD0: gradients exact for linear fields, C_i (x_j - x_i) W_ij in place of grad W_ij, "
               "momentum-conserving (Garcia-Senz et al. 2012); one more pass a step")
    STAGES = ("density", "matrix", "force")

    def __init__(self, values, star):
        if values.get("neighbours", "verlet") != "verlet":
            raise ConfigError("[effects.pressure] neighbours = \"all_pairs\" has no form in the iad scheme "
                              "(it runs on the Verlet list): use \"verlet\"")
        super().__init__(values, star)
        from toystar.physics import iad

        self._iad = iad
        self._forms = {id(self._sph.PRESSURE_FORCE): (iad.PRESSURE_FORCE_IAD,) * 2}

    def _scheme_terms(self):
        return (self._iad.MATRIX_PASS,)

    def _own_terms(self, stage):
        return (self._iad.MATRIX_PASS,) if stage == "matrix" else super()._own_terms(stage)

    def join(self, effects):
        """As the grad-h scheme's; no effect may join the matrix stage (its pass writes
        the force's factors)."""
        for effect in effects:
            if "matrix" in effect.pair_terms():
                raise ConfigError(f"[effects.{effect.name}] has pair terms for the iad scheme's own 'matrix' stage")
        super().join(effects)

    def fallback_count(self):
        """How many particles kept the standard gradient at the last step (their tau
        ill-conditioned), or None before the first."""
        if self.rho is None:
            return None
        return int(np.sum(self._sorted.iad_weight == 0.0))

    def summary_entries(self, state):
        out = super().summary_entries(state)
        out["iad_fallback_particles"] = self.fallback_count()
        return out
