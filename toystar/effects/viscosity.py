"""Artificial viscosity: Monaghan's (1997) signal-velocity form, in the scheme's force
pass, with a registered switch (toystar/effects/switches/)."""

import numpy as np

from toystar.effects.base import Effect
from toystar.effects.switches import REGISTRY as SWITCHES
from toystar.schema import Param, non_negative, one_of


class Viscosity(Effect):
    """Monaghan's (1997) signal-velocity artificial viscosity (docs/physics.md §13):

    dv_i/dt = -sum_j m_j Pi_ij grad_i W(r_ij, H_ij)   for approaching pairs (w_ij < 0),
    Pi_ij = -(alpha/2) v_sig w_ij / rho_ij,  v_sig = c_i + c_j - beta w_ij,
    w_ij = v_ij . r_ij / |r_ij|,  rho_ij = (rho_i + rho_j)/2.

    alpha scales the whole term (the linear and the quadratic, beta, parts); alpha = 1,
    beta = 2 are Monaghan's. The pair term is ``viscosity_term`` in
    toystar/physics/sph.py; this effect contributes it to the force stage of the run's
    scheme (toystar/schemes/: one pass for the pressure and the viscosity), so it
    requires [effects.pressure] and has no pass of its own.

    The toy star is barotropic (no internal-energy equation to heat): the kinetic
    energy the viscosity removes leaves the system, as damping's does. It is booked in
    ``lost_energy`` (the diagnostics column E_lost_viscous), so that E_total +
    E_lost_viscous (+ the damping's loss) stays E(0) to the integrator's accuracy.

    ``switch`` (docs/physics.md §18) is one of the registered switches
    (toystar/effects/switches/): "balsara" scales Pi_ij by Balsara's (1995) f;
    "cullen-dehnen" gives every particle its own alpha_i, alpha then being the most it
    reaches, updated after each step (it needs dt) and kept in the snapshots and their
    restart data. The switch owns its terms and its state; this effect the velocities
    its terms read and the energy the viscosity takes.
    """

    name = "viscosity"
    summary = "artificial viscosity, Monaghan (1997) signal velocity (in the pressure pass)"
    equation = "dv_i/dt = -sum_j m_j Pi_ij grad W_ij, Pi_ij = -(alpha/2) v_sig w_ij / rho_ij for w_ij < 0"
    params = {
        "alpha": Param("float", 1.0, "strength alpha of the viscosity (0 turns it off)", non_negative),
        "beta": Param("float", 2.0, "beta: the signal velocity's term in the approach speed, "
                      "v_sig = c_i + c_j - beta w_ij", non_negative),
        "switch": Param("str", "none", "; ".join(cls.help for cls in reversed(SWITCHES.values())),
                        one_of(*SWITCHES)),
        **{k: p for cls in SWITCHES.values() for k, p in cls.params.items()},
    }

    def __init__(self, values, star):
        super().__init__(values, star)
        from toystar.neighbours import velocities

        self._passes = velocities
        self.alpha, self.beta = self.values["alpha"], self.values["beta"]
        self.switch = SWITCHES[self.values["switch"]](self.values)
        # the velocities go into cell order before the step's first pass with these terms
        self._first_stage = "density" if "density" in self.switch.pair_terms() else "force"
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
        return SWITCHES[values["switch"]].provides(values)

    def pair_terms(self):
        return self.switch.pair_terms()

    def pair_constants(self):
        return {"alpha": self.switch.alpha_constant(self.alpha), "beta": self.beta}

    def before_pass(self, stage, state, nl, P):
        """Before a pass with its terms: the switch's fields into the list's cell order
        P, and before the first, the velocities (the viscous accelerations zeroed: the
        pass writes them). The first pass of a resumed run takes the velocities its
        snapshot saved for it (restart_data)."""
        self.switch.before_pass(stage, state, nl, P)
        if stage != self._first_stage:  # gathered for the density pass already
            return
        v = state.v if self._resumed_velocities is None else self._resumed_velocities
        self._resumed_velocities = None
        self._passes.gather_velocities(nl.perm, v, P.vx, P.vy, P.vz, P.avx, P.avy, P.avz)
        self._nl, self._sorted = nl, P

    def _viscous_power(self, state):
        P = self._sorted
        return self._passes.viscous_power(self._nl.perm, P.m, state.v, P.avx, P.avy, P.avz)

    def after_step(self, state, dt):
        """Book the energy the viscous force took over a step of dt (dt = 0: the state a
        run starts or resumes from), then step the switch's state.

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
        self.switch.after_step(self._sorted, self._nl.perm, dt)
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
        return {"viscous_energy_lost": self.lost_energy, **self.switch.summary_entries()}

    def snapshot_fields(self, state):
        return self.switch.snapshot_fields()

    def restart_data(self):
        if self._power is None:
            return {}
        data = {"viscous_energy_lost": np.array([self.lost_energy]), "viscous_power": np.array([self._power])}
        perm = None
        if self._sorted is not None:
            # the last force pass saw the velocities of the step's last kick (leapfrog's
            # v_(n+1/2)), not the synchronous v_(n+1) the snapshot holds: the force at the
            # same x differs, and so would every step after a resume
            perm, P = self._nl.perm, self._sorted
            v = np.empty((perm.shape[0], 3))
            v[perm] = np.column_stack((P.vx[:perm.shape[0]], P.vy[:perm.shape[0]], P.vz[:perm.shape[0]]))
            data["viscous_force_velocities"] = v
        data.update(self.switch.restart_data(self._sorted, perm))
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
        self.switch.restore(data, state, fields)
