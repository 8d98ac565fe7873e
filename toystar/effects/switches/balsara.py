"""The Balsara (1995) switch: Pi_ij scaled by (f_i + f_j)/2, off in shear flows; its
terms are toystar/physics/balsara.py's. Stateless."""

from toystar.effects.switches.base import Switch


class Balsara(Switch):
    name = "balsara"
    help = ("'balsara': Pi_ij scaled by the Balsara (1995) switch (f_i + f_j)/2, f = |div v|/(|div v| + |curl v| "
            "+ 1e-4 c/H), off in shear flows")

    def pair_terms(self):  # div v and curl v in the density pass, the switched term in the force pass
        from toystar.physics.balsara import SWITCHED_VISCOSITY, VELOCITY_DERIVATIVES

        return {"density": (VELOCITY_DERIVATIVES,), "force": (SWITCHED_VISCOSITY,)}


SWITCH = Balsara
