"""The Cullen & Dehnen (2010) switch: every particle's own alpha_i, raised where the
flow starts to converge and decaying elsewhere; its terms and its update are
toystar/physics/cullen_dehnen.py's. Stateful: alpha_i and the previous step's div v
are kept between steps, in the snapshots (alpha_i, PartType0/ViscosityParameters) and
in their restart data, so that a resumed run goes on bit for bit.
"""

import numpy as np

from toystar.effects.switches.base import Switch
from toystar.schema import Param, positive


class CullenDehnen(Switch):
    name = "cullen-dehnen"
    help = ("'cullen-dehnen': each particle's own alpha_i (Cullen & Dehnen 2010), up to alpha where the flow "
            "starts to converge, decaying elsewhere")
    params = {"decay_length": Param("float", 0.05, "the Cullen-Dehnen switch's l: alpha_i decays on tau = "
                                    "H_i/(2 l c_i) (read with switch = 'cullen-dehnen' only)", positive)}

    def __init__(self, values):
        super().__init__(values)
        self.alpha_max, self.decay_length = values["alpha"], values["decay_length"]
        # in the particles' order: alpha_i and the div v of the previous step (d(div v)/dt,
        # R_i); a resumed run's first force pass takes the alpha_i the uninterrupted
        # run's pass had (restart_data)
        self.alpha_i = self._div_before = self._resumed_alpha = None

    @staticmethod
    def provides(values):
        return {"viscosity_alpha": "alpha_i of the Cullen-Dehnen switch"}

    def pair_terms(self):  # the velocity gradient in the density pass, alpha_i in the force pass
        from toystar.physics.cullen_dehnen import SWITCHED_VISCOSITY, VELOCITY_GRADIENT

        return {"density": (VELOCITY_GRADIENT,), "force": (SWITCHED_VISCOSITY,)}

    def alpha_constant(self, alpha):
        return 1.0  # the term scales the viscosity of alpha = 1 by the pair's alpha_i

    def before_pass(self, stage, state, nl, P):
        """The density pass reads the previous step's div v, the force pass alpha_i."""
        if self.alpha_i is None or self.alpha_i.shape[0] != state.n:
            self.alpha_i = np.zeros(state.n)  # alpha_min = 0: a quiet start has no viscosity
        if stage == "density":  # (0 before the first step: R_i = 0 has no sign)
            np.take(self._div_before if self._div_before is not None else np.zeros(state.n), nl.perm,
                    out=P.div_v_before)
        else:
            alpha = self.alpha_i if self._resumed_alpha is None else self._resumed_alpha
            self._resumed_alpha = None
            np.take(alpha, nl.perm, out=P.alpha_visc)

    def after_step(self, P, perm, dt):
        """alpha_i over the step of dt from the last density pass (dt = 0, the state a run
        starts from: its div v becomes the previous step's; a resumed run keeps its own)."""
        from toystar.physics.cullen_dehnen import update_alpha

        if self._div_before is None:
            self._div_before = np.empty(perm.shape[0])
            self._div_before[perm] = P.div_v
        elif dt > 0.0:
            update_alpha(perm, P.div_v, P.shear_limiter, P.c, P.inv_h, self._div_before, self.alpha_i, self.alpha_max,
                         self.decay_length, dt)

    def summary_entries(self):
        return {"viscosity_alpha_max": float(np.max(self.alpha_i))} if self.alpha_i is not None else {}

    def snapshot_fields(self):
        return {"viscosity_alpha": self.alpha_i} if self.alpha_i is not None else {}

    def restart_data(self, P, perm):
        data = {}
        if P is not None:  # the alpha_i the last force pass read (alpha_i is one step on)
            alpha = np.empty(perm.shape[0])
            alpha[perm] = P.alpha_visc
            data["viscosity_force_alpha"] = alpha
        if self._div_before is not None:
            data["viscosity_div_v_before"] = self._div_before
        return data

    def restore(self, data, state, fields):
        if "viscosity_div_v_before" not in data:
            return
        if "viscosity_alpha" not in fields:
            raise ValueError("no PartType0/ViscosityParameters (the switch's alpha_i) beside its restart data")
        self.alpha_i, self._div_before = (_saved_field(a, state) for a in
                                          (fields["viscosity_alpha"], data["viscosity_div_v_before"]))
        if "viscosity_force_alpha" in data:
            self._resumed_alpha = _saved_field(data["viscosity_force_alpha"], state)


def _saved_field(a, state):
    a = np.array(a, dtype=np.float64)
    if a.shape != (state.n,):
        raise ValueError(f"a viscosity switch field of shape {a.shape}, not ({state.n},)")
    return a


SWITCH = CullenDehnen
