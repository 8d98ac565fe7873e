"""Artificial viscosity: Monaghan's (1997) signal-velocity form, in the pressure pass."""

import numpy as np

from toystar.effects.base import Effect
from toystar.schema import Param, non_negative, one_of, positive


class Viscosity(Effect):
    """Monaghan's (1997) signal-velocity artificial viscosity (docs/physics.md §13):

    dv_i/dt = -sum_j m_j Pi_ij grad_i W(r_ij, H_ij)   for approaching pairs (w_ij < 0),
    Pi_ij = -(alpha/2) v_sig w_ij / rho_ij,  v_sig = c_i + c_j - beta w_ij,
    w_ij = v_ij . r_ij / |r_ij|,  rho_ij = (rho_i + rho_j)/2.

    alpha scales the whole term (the linear and the quadratic, beta, parts); alpha = 1,
    beta = 2 are Monaghan's. The pair term is ``viscosity_term`` in
    toystar/physics/sph.py; it runs inside the pressure effect's force pass (one pass
    for both), so this effect requires [effects.pressure] and has no pass of its own.

    The toy star is barotropic (no internal-energy equation to heat): the kinetic
    energy the viscosity removes leaves the system, as damping's does. It is booked in
    ``lost_energy`` (the diagnostics column E_lost_viscous), so that E_total +
    E_lost_viscous (+ the damping's loss) stays E(0) to the integrator's accuracy.

    ``switch`` (docs/physics.md §18): "balsara" scales Pi_ij by Balsara's (1995) f
    (physics/balsara.py); "cullen-dehnen" gives every particle its own alpha_i
    (physics/cullen_dehnen.py), alpha then being the most it reaches, updated after
    each step (it needs dt) and kept in the snapshots and their restart data.
    """

    name = "viscosity"
    summary = "artificial viscosity, Monaghan (1997) signal velocity (in the pressure pass)"
    equation = "dv_i/dt = -sum_j m_j Pi_ij grad W_ij, Pi_ij = -(alpha/2) v_sig w_ij / rho_ij for w_ij < 0"
    params = {
        "alpha": Param("float", 1.0, "strength alpha of the viscosity (0 turns it off)", non_negative),
        "beta": Param("float", 2.0, "beta: the signal velocity's term in the approach speed, "
                      "v_sig = c_i + c_j - beta w_ij", non_negative),
        "switch": Param("str", "none", "'cullen-dehnen': each particle's own alpha_i (Cullen & Dehnen 2010), up to "
                        "alpha where the flow starts to converge, decaying elsewhere; 'balsara': Pi_ij scaled by the "
                        "Balsara (1995) switch (f_i + f_j)/2, f = |div v|/(|div v| + |curl v| + 1e-4 c/H), off in "
                        "shear flows; 'none': no switch", one_of("none", "balsara", "cullen-dehnen")),
        "decay_length": Param("float", 0.05, "the Cullen-Dehnen switch's l: alpha_i decays on tau = H_i/(2 l c_i) "
                              "(read with switch = 'cullen-dehnen' only)", positive),
    }
    def __init__(self, values, star):
        super().__init__(values, star)
        from toystar.neighbours import velocities

        self._passes = velocities
        self.alpha, self.beta = values["alpha"], values["beta"]
        self.switch = self.values["switch"]
        # the switches that read the velocity's derivatives, summed in the density pass
        self.derivatives = self.switch in ("balsara", "cullen-dehnen")
        self.cullen_dehnen = self.switch == "cullen-dehnen"
        self.decay_length = self.values["decay_length"]
        # the Cullen-Dehnen switch's state, in the particles' order: alpha_i and the div v
        # of the previous step (d(div v)/dt, R_i); a resumed run's first force pass takes
        # the alpha_i the uninterrupted run's pass had (restart_data)
        self.alpha_i = self._div_before = self._resumed_alpha = None
        self.lost_energy = 0.0  # the kinetic energy the viscous force has removed so far
        self._power = None  # sum m v . a_visc at the end of the last step (v synchronous)
        self._nl = self._sorted = None  # the list and the particles of the last force pass
        # a resumed run's first force pass: the velocities the uninterrupted run's pass saw
        self._resumed_velocities = None

    @staticmethod
    def needs(values):
        why = "the viscosity (its term reads {} in the pressure force's pass)"
        return {"sound_speed": why.format("c_i"), "density": why.format("rho_i"),
                "smoothing_length": why.format("H_i")}

    @staticmethod
    def provides(values):
        if values["switch"] == "cullen-dehnen":
            return {"viscosity_alpha": "alpha_i of the Cullen-Dehnen switch"}
        return {}

    def pair_terms(self):
        if self.cullen_dehnen:  # the velocity gradient in the density pass, alpha_i in the force pass
            from toystar.physics.cullen_dehnen import SWITCHED_VISCOSITY, VELOCITY_GRADIENT

            return {"density": (VELOCITY_GRADIENT,), "force": (SWITCHED_VISCOSITY,)}
        if self.switch == "balsara":  # div v and curl v in the density pass, the switched term in the force pass
            from toystar.physics.balsara import SWITCHED_VISCOSITY, VELOCITY_DERIVATIVES

            return {"density": (VELOCITY_DERIVATIVES,), "force": (SWITCHED_VISCOSITY,)}
        from toystar.physics.sph import VISCOSITY

        return {"force": (VISCOSITY,)}

    def pair_constants(self):
        # the Cullen-Dehnen term scales the viscosity of alpha = 1 by the pair's alpha_i
        return {"alpha": 1.0 if self.cullen_dehnen else self.alpha, "beta": self.beta}

    def before_pass(self, stage, state, nl, P):
        """Before the first pass with its terms: the velocities into the list's cell
        order (the viscous accelerations zeroed: the pass writes them). The first pass of
        a resumed run takes the velocities its snapshot saved for it (restart_data). The
        Cullen-Dehnen switch's density pass reads the previous step's div v, its force
        pass alpha_i, both into cell order."""
        if self.cullen_dehnen:
            self._gather_switch(stage, state, nl, P)
        if self.derivatives and stage == "force":  # gathered for the density pass already
            return
        v = state.v if self._resumed_velocities is None else self._resumed_velocities
        self._resumed_velocities = None
        self._passes.gather_velocities(nl.perm, v, P.vx, P.vy, P.vz, P.avx, P.avy, P.avz)
        self._nl, self._sorted = nl, P

    def _gather_switch(self, stage, state, nl, P):
        if self.alpha_i is None or self.alpha_i.shape[0] != state.n:
            self.alpha_i = np.zeros(state.n)  # alpha_min = 0: a quiet start has no viscosity
        if stage == "density":  # (0 before the first step: R_i = 0 has no sign)
            np.take(self._div_before if self._div_before is not None else np.zeros(state.n), nl.perm,
                    out=P.div_v_before)
        else:
            alpha = self.alpha_i if self._resumed_alpha is None else self._resumed_alpha
            self._resumed_alpha = None
            np.take(alpha, nl.perm, out=P.alpha_visc)

    def _update_switch(self, dt):
        """alpha_i over the step of dt from the last density pass (dt = 0, the state a run
        starts from: its div v becomes the previous step's; a resumed run keeps its own)."""
        from toystar.physics.cullen_dehnen import update_alpha

        P, perm = self._sorted, self._nl.perm
        if self._div_before is None:
            self._div_before = np.empty(perm.shape[0])
            self._div_before[perm] = P.div_v
        elif dt > 0.0:
            update_alpha(perm, P.div_v, P.shear_limiter, P.c, P.inv_h, self._div_before, self.alpha_i, self.alpha,
                         self.decay_length, dt)

    def _viscous_power(self, state):
        P = self._sorted
        return self._passes.viscous_power(self._nl.perm, P.m, state.v, P.avx, P.avy, P.avz)

    def after_step(self, state, dt):
        """Book the energy the viscous force took over a step of dt (dt = 0: the state a
        run starts or resumes from).

        With kick-drift-kick, the kicks that use the acceleration a_n = a(x_n, v_(n-1/2))
        move v from v_(n-1/2) to v_(n+1/2), a straight line through the synchronous v_n:
        its exact work sum m a_visc,n . (v_(n-1/2) + v_(n+1/2))/2 dt is dt P_n, with
        P_n = sum m v_n . a_visc,n. Booked a step at a time, (P_n + P_(n+1)) dt/2 (the
        trapezoid), it differs from that by (Q_n - Q_(n+1)) dt^2/8, Q = sum m a . a_visc,
        which telescopes over the run: the booking is exact to a term O(dt^2) at its
        ends. (P with v_(n+1/2), the velocity the force sees, would be off by Q dt/2
        every step.) With euler and yoshida4 the trapezoid is exact to their order or
        to 2nd order."""
        power = self._viscous_power(state)
        if self.cullen_dehnen:
            self._update_switch(dt)
        if self._power is not None and dt > 0.0:
            self.lost_energy -= 0.5 * (self._power + power) * dt
        if dt > 0.0 or self._power is None:  # a resumed run keeps the saved power
            self._power = power

    def losses(self):
        return {"viscous": self.lost_energy}

    def time_scales(self, state):
        c = state.fields.get("sound_speed")
        if c is None or state.h is None or not state.n:
            return {}
        # the largest signal velocity a pair can have: c_i + c_j - beta w_ij, |w_ij| <= 2 |v|max
        vmax = float(np.sqrt(np.max(np.sum(state.v ** 2, axis=1))))
        signal = 2.0 * float(np.max(c)) + 2.0 * self.beta * vmax
        return {"viscous signal h/(2c + 2 beta |v|)": float(np.min(state.h)) / signal} if signal > 0 else {}

    def summary_entries(self, state):
        out = {"viscous_energy_lost": self.lost_energy}
        if self.alpha_i is not None:
            out["viscosity_alpha_max"] = float(np.max(self.alpha_i))
        return out

    def snapshot_fields(self, state):
        return {"viscosity_alpha": self.alpha_i} if self.alpha_i is not None else {}

    def restart_data(self):
        if self._power is None:
            return {}
        data = {"viscous_energy_lost": np.array([self.lost_energy]), "viscous_power": np.array([self._power])}
        if self._sorted is not None:
            # the last force pass saw the velocities of the step's last kick (leapfrog's
            # v_(n+1/2)), not the synchronous v_(n+1) the snapshot holds: the force at the
            # same x differs, and so would every step after a resume
            perm, P = self._nl.perm, self._sorted
            v = np.empty((perm.shape[0], 3))
            v[perm] = np.column_stack((P.vx[:perm.shape[0]], P.vy[:perm.shape[0]], P.vz[:perm.shape[0]]))
            data["viscous_force_velocities"] = v
            if self.cullen_dehnen:  # the alpha_i the last force pass read (alpha_i is one step on)
                alpha = np.empty(perm.shape[0])
                alpha[perm] = P.alpha_visc
                data["viscosity_force_alpha"] = alpha
        if self._div_before is not None:
            data["viscosity_div_v_before"] = self._div_before
        return data

    def restore(self, data, state, fields):
        if "viscous_energy_lost" in data:
            self.lost_energy = float(np.asarray(data["viscous_energy_lost"]).reshape(-1)[0])
            self._power = float(np.asarray(data["viscous_power"]).reshape(-1)[0])
        saved = data.get("viscous_force_velocities")
        if saved is not None:  # (a snapshot of an older toystar: the synchronous v, as before)
            saved = np.array(saved, dtype=np.float64)
            if saved.shape != state.v.shape:
                raise ValueError(f"viscous_force_velocities of shape {saved.shape}, not {state.v.shape}")
            self._resumed_velocities = saved
        if self.cullen_dehnen and "viscosity_div_v_before" in data:
            if "viscosity_alpha" not in fields:
                raise ValueError("no PartType0/ViscosityParameters (the switch's alpha_i) beside its restart data")
            self.alpha_i, self._div_before = (self._saved_field(a, state) for a in
                                              (fields["viscosity_alpha"], data["viscosity_div_v_before"]))
            if "viscosity_force_alpha" in data:
                self._resumed_alpha = self._saved_field(data["viscosity_force_alpha"], state)

    @staticmethod
    def _saved_field(a, state):
        a = np.array(a, dtype=np.float64)
        if a.shape != (state.n,):
            raise ValueError(f"a viscosity switch field of shape {a.shape}, not ({state.n},)")
        return a
