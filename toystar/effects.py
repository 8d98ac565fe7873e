"""Effects: the forces a scene can name. Only the effects a scene names are built
and run, so a scene without ``pressure`` does no density sum and no neighbour search.

An effect is one small class: its equation and parameters in its docstring and
``params``, an ``accelerate`` that adds its position-dependent acceleration, and,
for a linear drag a = -rate v, a ``drag_rate`` the integrators' kicks solve exactly
(v' = a - rate v at fixed a), which is stable for any rate dt. To add an effect, write the
class and add it to ``REGISTRY``; the integrators and the driver never name effects.
"""

from math import sqrt

import numpy as np
from numba import njit, prange

from toystar.integrators import INTEGRATORS, oscillator_limit
from toystar.kernels import KERNEL_HELP, KERNELS
from toystar.neighbours import PARALLEL_MIN_PARTICLES, VerletList, scatter_sorted, scatter_sorted_parallel
from toystar.polytrope import linear_gravity_constant
from toystar.schema import Param, non_negative, one_of, positive
from toystar.sph import (
    density_all_pairs,
    density_pass,
    equation_of_state,
    force_pass,
    pressure_acceleration_all_pairs,
)


class Effect:
    """Base: no acceleration, no drag, no energy, no time scale."""

    name = ""
    summary = ""
    equation = ""
    params: dict = {}
    drag_rate = 0.0

    def __init__(self, values, star):
        self.values = values

    def accelerate(self, state, a):
        """Add this effect's acceleration at state.x to a (N, 3)."""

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

    def restart_data(self):
        """Arrays a resumed run needs to continue bit for bit."""
        return {}

    def restore(self, data):
        pass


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

    def _allocate(self, state):
        if self.rho is None or self.rho.shape[0] != state.n:
            self.rho, self.p, self.c = (np.empty(state.n) for _ in range(3))
            # the same, p/rho^2 and the acceleration, in the neighbour list's cell order
            self._sorted = [np.empty(state.n) for _ in range(4)] + [np.empty((state.n, 3))]
        state.fields.update(density=self.rho, pressure=self.p, sound_speed=self.c)

    def accelerate(self, state, a):
        self._allocate(state)
        x, m = state.x, state.m
        if self.verlet is None:
            density_all_pairs(x, m, self.h, self.kernel, self.rho)
            equation_of_state(self.rho, self.K, self.gamma, self.p, self.c)
            pressure_acceleration_all_pairs(x, m, self.rho, self.p, self.h, self.kernel, a)
            self.pair_evaluations += 2 * state.n * state.n
            return
        nl = self.verlet
        nl.update(x, m, state.step)  # also copies x, m into the list's cell order: nl.X, .Y, .Z, .m
        rho_s, p_s, c_s, p_over_rho2, a_s = self._sorted
        density_pass(nl.X, nl.Y, nl.Z, nl.m, self.h, self.kernel, nl.start, nl.index, self.K,
                     self.gamma, rho_s, p_s, c_s, p_over_rho2)
        force_pass(nl.X, nl.Y, nl.Z, nl.m, p_over_rho2, self.h, self.kernel, nl.start, nl.index, a_s)
        scatter = scatter_sorted_parallel if state.n >= PARALLEL_MIN_PARTICLES else scatter_sorted
        scatter(nl.perm, rho_s, p_s, c_s, a_s, self.rho, self.p, self.c, a)
        self.pair_evaluations += 2 * nl.pairs

    def energies(self, state):
        u = self.K * self.rho ** (self.gamma - 1.0) / (self.gamma - 1.0)
        return {"internal": float(np.sum(state.m * u))}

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
def _add_linear_gravity_serial(x, lam, a):
    for i in range(x.shape[0]):
        for d in range(3):
            a[i, d] -= lam * x[i, d]


@njit(parallel=True, cache=True)
def _add_linear_gravity_parallel(x, lam, a):
    for i in prange(x.shape[0]):
        for d in range(3):
            a[i, d] -= lam * x[i, d]


def _add_linear_gravity(x, lam, a):
    # waking the second OpenMP thread costs more than the whole loop below this size
    # (measured: 95 us a call at N = 1000 in parallel); each element is the same either way
    if x.shape[0] >= PARALLEL_MIN_PARTICLES:
        _add_linear_gravity_parallel(x, lam, a)
    else:
        _add_linear_gravity_serial(x, lam, a)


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

    def accelerate(self, state, a):
        _add_linear_gravity(state.x, self.lam, a)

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
