"""Effects: the forces a scene can name. Only the effects a scene names are built
and run, so a scene without ``pressure`` does no density sum and no neighbour search.

An effect is one small class: its equation and parameters in its docstring and
``params``. It acts through any of three terms, a = field(x) - k x - rate v:

* ``accelerate(state, a)`` adds a position-dependent acceleration (the pressure force);
* ``spring_constant`` k of a linear restoring force a = -k x (the linear gravity);
* ``drag_rate`` of a linear drag a = -rate v (the damping).

The integrators apply the two linear terms inside their own passes over the particles
(the drag solved exactly, v' = a - rate v at fixed a, stable for any rate dt), so a
scene of linear effects costs two passes a step. An effect also says what it adds to
the outputs: ``attributes`` (scalars such as h or lambda), ``snapshot_fields`` (the
per-particle datasets) and ``summary_entries``. To add an effect, write the class and
add it to ``REGISTRY``; the integrators and the driver never name effects.
"""

from math import sqrt
from time import perf_counter

import numpy as np
from numba import njit

from toystar.integrators import schemes as integrators
from toystar.integrators.schemes import INTEGRATORS, oscillator_limit
from toystar.neighbours.verlet import PARALLEL_MIN_PARTICLES, VerletList, scatter_sorted, scatter_sorted_parallel
from toystar.physics.kernels import KERNEL_HELP, KERNELS
from toystar.physics.polytrope import linear_gravity_constant
from toystar.physics.sph import (
    density_all_pairs,
    density_pass,
    equation_of_state,
    force_pass,
    pressure_acceleration_all_pairs,
)
from toystar.schema import Param, non_negative, one_of, positive


class Effect:
    """Base: no acceleration, no drag, no energy, no time scale, nothing in the outputs."""

    name = ""
    summary = ""
    equation = ""
    params: dict = {}
    drag_rate = 0.0  # a = -drag_rate v
    spring_constant = 0.0  # a = -spring_constant x
    # accelerate(state, a): add the effect's position-dependent acceleration at state.x
    # to a (N, 3); None for an effect that acts only through its linear terms
    accelerate = None

    def __init__(self, values, star):
        self.values = values

    def energies(self, state):
        """{name: energy} this effect stores (potential, internal)."""
        return {}

    def time_scales(self, state):
        """{description: seconds}: the scales an adaptive step must resolve."""
        return {}

    def stability_limits(self, integrator, drag_rate):
        """{description: largest stable dt} of a fixed step with `integrator` (a name) under
        the scene's total linear drag, where one is known up front."""
        return {}

    def attributes(self):
        """{name: scalar} describing the run in its outputs (snapshot Parameters, summary)."""
        return {}

    def snapshot_fields(self, state):
        """{dataset name: (N,) array} for the snapshots' PartType0 group."""
        return {}

    def summary_entries(self, state):
        """{key: value} for summary.json at the end of a run."""
        return {}

    def time_split(self):
        """{what: wall seconds} this effect spent in its passes over the particles so
        far (the run's summary splits the time loop with these)."""
        return {}

    def restart_data(self):
        """Arrays a resumed run needs to continue bit for bit."""
        return {}

    def restore(self, data):
        pass


class System:
    """The scene's effects as the integrators see them: the linear terms summed into
    ``spring_constant`` and ``drag_rate``, the rest as one field acceleration."""

    def __init__(self, effects):
        self.effects = effects
        self.drag_rate = sum(e.drag_rate for e in effects)
        self.spring_constant = sum(e.spring_constant for e in effects)
        self.field_effects = [e for e in effects if e.accelerate is not None]
        self.force_passes = 0  # acceleration evaluations

    def field_acceleration(self, state):
        """state.a <- the sum of the effects' field accelerations at state.x; False (and
        state.a left alone) when no effect has one."""
        self.force_passes += 1
        if not self.field_effects:
            return False
        state.a.fill(0.0)
        for effect in self.field_effects:
            effect.accelerate(state, state.a)
        return True

    def accelerate(self, state):
        """state.a <- the whole acceleration at state.x (drag excluded); returns the first
        particle with a non-finite x, v or a, or -1."""
        return integrators.accelerate(state, self)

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


class Pressure(Effect):
    """SPH pressure force of a polytropic gas.

    rho_i = sum_j m_j W_ij                                   (sheet eq. 1)
    p_i = K rho_i^gamma,  gamma = 1 + 1/n,  c_i = sqrt(gamma p_i / rho_i)
    dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij   (sheet eq. 2)

    K and n come from [star]; h is the kernel's support radius.
    """

    name = "pressure"
    summary = "SPH density (eq. 1), polytropic EOS and pressure force (eq. 2)"
    equation = "dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij, p = K rho^(1+1/n)"
    params = {
        "h": Param("float", 0.2, "smoothing length: the kernel's support radius", positive),
        "kernel": Param("str", "cubic_spline", "kernel: " + "; ".join(
            f"{k} ({v})" for k, v in KERNEL_HELP.items()), one_of(*KERNELS)),
        "neighbours": Param("str", "verlet", "neighbour search: 'verlet' (cell list + "
                            "Verlet list, O(N)) or 'all_pairs' (the O(N^2) reference)",
                            one_of("verlet", "all_pairs")),
        "skin": Param(("float", "auto"), "auto", "Verlet-list skin as a fraction of h, or \"auto\": "
                      "chosen at each rebuild from how fast the particles move", non_negative),
    }

    def __init__(self, values, star):
        super().__init__(values, star)
        self.h = values["h"]
        self.kernel = KERNELS[values["kernel"]]
        self.K = star["K"]
        self.gamma = 1.0 + 1.0 / star["n"]
        self.verlet = VerletList(self.h, values["skin"]) if values["neighbours"] == "verlet" else None
        self.rho = self.p = self.c = None
        self.pair_evaluations = 0  # (i, j) terms visited, density and force passes together
        # wall seconds in the neighbour search (a Verlet list only), eq. (1) with the EOS, and
        # eq. (2)
        self.seconds = dict.fromkeys((["neighbour lists"] if self.verlet is not None else [])
                                     + ["density (eq. 1)", "pressure force (eq. 2)"], 0.0)

    def _allocate(self, state):
        if self.rho is None or self.rho.shape[0] != state.n:
            self.rho, self.p, self.c = (np.empty(state.n) for _ in range(3))
            # the same, p/rho^2 and the acceleration, in the neighbour list's cell order
            self._sorted = [np.empty(state.n) for _ in range(4)] + [np.empty((state.n, 3))]
        state.fields.update(density=self.rho, pressure=self.p, sound_speed=self.c)

    def accelerate(self, state, a):
        self._allocate(state)
        x, m = state.x, state.m
        seconds = self.seconds
        if self.verlet is None:
            t0 = perf_counter()
            density_all_pairs(x, m, self.h, self.kernel, self.rho)
            equation_of_state(self.rho, self.K, self.gamma, self.p, self.c)
            t1 = perf_counter()
            pressure_acceleration_all_pairs(x, m, self.rho, self.p, self.h, self.kernel, a)
            seconds["density (eq. 1)"] += t1 - t0
            seconds["pressure force (eq. 2)"] += perf_counter() - t1
            self.pair_evaluations += 2 * state.n * state.n
            return
        nl = self.verlet
        t0 = perf_counter()
        nl.update(x, m, state.step)  # also puts x (and, once per list, m) in cell order: nl.X, .Y, .Z, .m
        t1 = perf_counter()
        rho_s, p_s, c_s, p_over_rho2, a_s = self._sorted
        density_pass(nl.X, nl.Y, nl.Z, nl.m, self.h, self.kernel, nl.start, nl.end, nl.index, self.K,
                     self.gamma, rho_s, p_s, c_s, p_over_rho2)
        t2 = perf_counter()
        force_pass(nl.X, nl.Y, nl.Z, nl.m, p_over_rho2, self.h, self.kernel, nl.start, nl.end, nl.index, a_s)
        scatter = scatter_sorted_parallel if state.n >= PARALLEL_MIN_PARTICLES else scatter_sorted
        scatter(nl.perm, rho_s, p_s, c_s, a_s, self.rho, self.p, self.c, a)
        t3 = perf_counter()
        seconds["neighbour lists"] += t1 - t0
        seconds["density (eq. 1)"] += t2 - t1
        seconds["pressure force (eq. 2)"] += t3 - t2
        self.pair_evaluations += 2 * nl.pairs

    def internal_energy(self):
        """u = K rho^(gamma - 1) / (gamma - 1) per unit mass."""
        return self.K * self.rho ** (self.gamma - 1.0) / (self.gamma - 1.0)

    def energies(self, state):
        return {"internal": float(np.sum(state.m * self.internal_energy()))}

    def attributes(self):
        return {"h": self.h}

    def snapshot_fields(self, state):
        if self.rho is None:
            return {}
        return {"Density": self.rho, "Pressure": self.p, "SoundSpeed": self.c,
                "InternalEnergy": self.internal_energy(), "SmoothingLength": np.full(state.n, self.h)}

    def summary_entries(self, state):
        out = {"central_density": float(np.max(self.rho)), "pair_evaluations": self.pair_evaluations}
        if self.verlet is not None:
            out["neighbour_list_builds"] = self.verlet.builds
        return out

    def time_split(self):
        return dict(self.seconds)

    def time_scales(self, state):
        speed = self.c + np.sqrt(np.sum(state.v ** 2, axis=1))
        amax = float(np.sqrt(np.max(np.sum(state.a ** 2, axis=1)))) if state.n else 0.0
        scales = {"sound crossing h/(c+|v|)": float(self.h / np.max(speed))}
        if amax > 0.0:
            scales["acceleration sqrt(h/|a|)"] = sqrt(self.h / amax)
        return scales

    def restart_data(self):
        if self.verlet is None or self.verlet.x_ref is None:
            return {}
        # the list is a function of these alone: a resumed run rebuilds the same list
        return {f"neighbour_{k}": v for k, v in self.verlet.state().items()}

    def restore(self, data):
        state = {k[len("neighbour_"):]: v for k, v in data.items() if k.startswith("neighbour_")}
        if self.verlet is not None and "reference_positions" in state:
            self.verlet.restore(state)


@njit(cache=True)
def _sum_m_r2(x, m):
    s = 0.0  # serial: the same sum whatever the thread count
    for i in range(x.shape[0]):
        s += m[i] * (x[i, 0] * x[i, 0] + x[i, 1] * x[i, 1] + x[i, 2] * x[i, 2])
    return s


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
        self.lam = linear_gravity_constant(star["M"], star["R"], star["K"], star["n"]) if lam == "auto" else lam
        self.spring_constant = self.lam

    def attributes(self):
        return {"lambda": self.lam}

    def energies(self, state):
        return {"potential": 0.5 * self.lam * _sum_m_r2(state.x, state.m)}

    def time_scales(self, state):
        return {"gravity 1/sqrt(lambda)": 1.0 / sqrt(self.lam)}

    def stability_limits(self, integrator, drag_rate):
        # the integrator's own bound on x'' = -lambda x - nu v (leapfrog: 2/sqrt(lambda)
        # without drag), from its one-step map
        limit = oscillator_limit(INTEGRATORS[integrator], sqrt(self.lam), drag_rate)
        return {f"gravity ({integrator} on x'' = -lambda x - nu v)": limit}


class Damping(Effect):
    """Linear damping a = -nu v, solved exactly inside every kick
    (v <- exp(-nu t) v + a (1 - exp(-nu t))/nu), so it is stable for any nu dt.
    It removes energy at the rate sum_i m_i nu v_i^2."""

    name = "damping"
    summary = "linear damping a = -nu v (integrated exactly: stable for any nu dt)"
    equation = "a = -nu v"
    params = {"nu": Param("float", 0.1, "damping coefficient nu", non_negative)}

    def __init__(self, values, star):
        super().__init__(values, star)
        self.drag_rate = values["nu"]

    def time_scales(self, state):
        return {"damping 1/nu": 1.0 / self.drag_rate} if self.drag_rate > 0 else {}


REGISTRY = {cls.name: cls for cls in (Pressure, LinearGravity, Damping)}


def build_effects(effects_config, star):
    """Instantiate the effects a scene names, in a fixed order (the registry's)."""
    return [REGISTRY[name](values, star) for name, values in effects_config.items()]
